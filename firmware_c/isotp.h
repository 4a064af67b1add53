/**
 * @file isotp.h
 * @brief ISO-TP (ISO 15765-2:2016) on CAN FD, one endpoint (twin of firmware_py/isotp.py).
 *
 * One receive and one transmit channel, normal addressing: the caller hands isotp_rx_frame()
 * the frames of the request identifier, calls isotp_tick() once per 1 ms task run, and sends
 * what isotp_tx_frame() returns on the response identifier until it returns no frame. Every
 * call returns the ISOTP_IND_* bits it raised. The rules (frame checks, flow control, STmin,
 * padding, the N_As/N_Ar/N_Bs/N_Cr timeouts) are the Python module's docstring; the values
 * below mirror its constants (tests/test_isotp_twin.py checks that they agree).
 */
#ifndef FIRMWARE_C_ISOTP_H
#define FIRMWARE_C_ISOTP_H

#include "fw_types.h"

#ifdef __cplusplus
extern "C" {
#endif

#define ISOTP_BUF_SIZE 4095u
#define ISOTP_CAN_DL_MAX 64u
#define ISOTP_FF_DL_12BIT_MAX 4095u

#define ISOTP_PCI_SF 0u
#define ISOTP_PCI_FF 1u
#define ISOTP_PCI_CF 2u
#define ISOTP_PCI_FC 3u
#define ISOTP_FS_CTS 0u
#define ISOTP_FS_WAIT 1u
#define ISOTP_FS_OVFLW 2u
#define ISOTP_STMIN_RESERVED_MS 0x7Fu

#define N_OK 0u
#define N_TIMEOUT_A 1u
#define N_TIMEOUT_BS 2u
#define N_TIMEOUT_CR 3u
#define N_WRONG_SN 4u
#define N_INVALID_FS 5u
#define N_UNEXP_PDU 6u
#define N_BUFFER_OVFLW 7u

#define ISOTP_IND_RX_OK 0x01u
#define ISOTP_IND_RX_ERR 0x02u
#define ISOTP_IND_TX_OK 0x04u
#define ISOTP_IND_TX_ERR 0x08u

#define ISOTP_OK 0
#define ISOTP_E_CONFIG 1
#define ISOTP_E_BUSY 2
#define ISOTP_E_LENGTH 3
#define ISOTP_E_NULL 4

#define ISOTP_RX_IDLE 0u
#define ISOTP_RX_FC 1u
#define ISOTP_RX_CF 2u
#define ISOTP_TX_IDLE 0u
#define ISOTP_TX_FIRST 1u
#define ISOTP_TX_WAIT_FC 2u
#define ISOTP_TX_GAP 3u
#define ISOTP_TX_CF 4u

/** @brief The endpoint's parameters (IsotpConfig). */
typedef struct {
    uint8_t tx_dl;      /**< TX_DL: 8, 12, 16, 20, 24, 32, 48 or 64 */
    uint8_t padding;    /**< the padding byte */
    uint8_t block_size; /**< BS of the flow controls sent (0: no limit) */
    uint8_t st_min;     /**< STmin of the flow controls sent (0x00..0x7F, 0xF1..0xF9) */
    uint16_t n_as_ms;   /**< N_As, 1..65535 ticks */
    uint16_t n_ar_ms;   /**< N_Ar */
    uint16_t n_bs_ms;   /**< N_Bs */
    uint16_t n_cr_ms;   /**< N_Cr */
} isotp_config_t;

/** @brief One endpoint's state (Isotp). */
typedef struct {
    isotp_config_t cfg;  /**< copied by isotp_reset */
    uint8_t rx_state;    /**< ISOTP_RX_* */
    uint8_t rx_fs;       /**< flow status of the due flow control */
    uint8_t rx_dl;       /**< RX_DL: the first frame's CAN_DL */
    uint8_t rx_sn;       /**< SN of the next CF */
    uint8_t rx_bs_left;  /**< CFs until the next flow control (0: no limit) */
    uint8_t rx_result;   /**< N_* of the last ISOTP_IND_RX_ERR */
    uint8_t tx_state;    /**< ISOTP_TX_* */
    uint8_t tx_sn;       /**< SN of the next CF */
    uint8_t tx_bs;       /**< block size of the last CTS */
    uint8_t tx_bs_left;  /**< CFs until the next flow control (with tx_bs > 0) */
    uint8_t tx_stmin;    /**< STmin of the last CTS, ticks */
    uint8_t tx_gap;      /**< ticks until the next CF is due */
    uint8_t tx_result;   /**< N_* of the last ISOTP_IND_TX_ERR */
    uint8_t ind;         /**< ISOTP_IND_* of the last call */
    uint16_t rx_timer;   /**< ticks left of N_Ar or N_Cr */
    uint16_t rx_len;     /**< FF_DL (or SF_DL) of the message */
    uint16_t rx_pos;     /**< bytes received */
    uint16_t tx_timer;   /**< ticks left of N_As or N_Bs */
    uint16_t tx_len;     /**< bytes to send */
    uint16_t tx_pos;     /**< bytes sent */
    uint8_t rx_buf[ISOTP_BUF_SIZE];
    uint8_t tx_buf[ISOTP_BUF_SIZE];
} isotp_t;

/** @brief A CAN FD data length: 0..8, 12, 16, 20, 24, 32, 48, 64. */
bool isotp_can_dl_ok(uint32_t length);

/**
 * @brief SF_DL of a single frame of length bytes whose PCI type the caller checked, the payload's
 *        offset in *offset (1, or 2 with the CAN FD escape); 0 for an invalid one (Python
 *        isotp_sf_dl: the receive channel's and the functional requests' one rule).
 */
uint32_t isotp_sf_dl(const uint8_t *data, uint32_t length, uint32_t *offset);

/** @brief The CAN_DL a frame of length bytes (1..64) is padded to: 8, or the next CAN FD length. */
uint8_t isotp_padded_length(uint32_t length);

/** @brief Ticks a received STmin byte asks for (reserved values: ISOTP_STMIN_RESERVED_MS). */
uint8_t isotp_stmin_ticks(uint8_t st_min);

/** @brief TX_DL >= 8 a CAN FD length, STmin not reserved, every timeout 1..65535; false for NULL. */
bool isotp_config_ok(const isotp_config_t *cfg);

/**
 * @brief Both channels idle, buffers zeroed, the config copied.
 * @return ISOTP_OK; ISOTP_E_CONFIG when isotp_config_ok refuses it (cleared, its config all 0:
 *         not configured, every frame ignored, every send refused);
 *         ISOTP_E_NULL (nothing changed) for a NULL pointer.
 */
int32_t isotp_reset(isotp_t *ep, const isotp_config_t *cfg);

/**
 * @brief One frame received on the request identifier.
 * @return the ISOTP_IND_* raised; 0 (nothing changed) for a NULL endpoint, or NULL data with len > 0.
 */
uint8_t isotp_rx_frame(isotp_t *ep, const uint8_t *data, uint8_t len);

/** @brief One 1 ms tick: the timeouts and the STmin; returns the ISOTP_IND_* raised (0 for NULL). */
uint8_t isotp_tick(isotp_t *ep);

/**
 * @brief Start sending payload[0..length) (copied).
 * @return ISOTP_OK; ISOTP_E_BUSY while a transmission is in progress; ISOTP_E_LENGTH for 0 or more
 *         than ISOTP_BUF_SIZE bytes; ISOTP_E_CONFIG on an endpoint not configured; ISOTP_E_NULL
 *         for a NULL pointer (nothing changed).
 */
int32_t isotp_send(isotp_t *ep, const uint8_t *payload, uint32_t length);

/**
 * @brief The next frame to send, written into out[0..64) (the bytes after the frame zeroed).
 * @param[out] out_len its CAN_DL, 0 for none
 * @return the ISOTP_IND_* raised; 0 (nothing written) for a NULL pointer.
 */
uint8_t isotp_tx_frame(isotp_t *ep, uint8_t out[ISOTP_CAN_DL_MAX], uint8_t *out_len);

#ifdef __cplusplus
}
#endif

#endif /* FIRMWARE_C_ISOTP_H */
