/**
 * @file xcp.h
 * @brief XCP slave (ASAM MCD-1 XCP 1.x on CAN FD): calibration and measurement (twin of
 *        firmware_py/xcp.py; the commands, their checks, the parameters and the DAQ pool are
 *        described there).
 *
 * The caller hands xcp_rx_frame() every frame received on XCP_CMD_FRAME_ID, calls xcp_event()
 * once per 1 ms task run after the control step, and sends on XCP_RES_FRAME_ID what
 * xcp_tx_frame() gives until it gives 0. What the slave reads and writes of the ECU is the
 * application's, through xcp_app_t.
 */
#ifndef FIRMWARE_C_XCP_H
#define FIRMWARE_C_XCP_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define XCP_PID_RES 0xFFu
#define XCP_PID_ERR 0xFEu
#define XCP_PID_EV 0xFDu

#define XCP_CC_CONNECT 0xFFu
#define XCP_CC_DISCONNECT 0xFEu
#define XCP_CC_GET_STATUS 0xFDu
#define XCP_CC_SYNCH 0xFCu
#define XCP_CC_GET_COMM_MODE_INFO 0xFBu
#define XCP_CC_GET_ID 0xFAu
#define XCP_CC_SET_MTA 0xF6u
#define XCP_CC_UPLOAD 0xF5u
#define XCP_CC_SHORT_UPLOAD 0xF4u
#define XCP_CC_DOWNLOAD 0xF0u
#define XCP_CC_SET_CAL_PAGE 0xEBu
#define XCP_CC_GET_CAL_PAGE 0xEAu
#define XCP_CC_GET_PAG_PROCESSOR_INFO 0xE9u
#define XCP_CC_COPY_CAL_PAGE 0xE4u
#define XCP_CC_SET_DAQ_PTR 0xE2u
#define XCP_CC_WRITE_DAQ 0xE1u
#define XCP_CC_SET_DAQ_LIST_MODE 0xE0u
#define XCP_CC_GET_DAQ_LIST_MODE 0xDFu
#define XCP_CC_START_STOP_DAQ_LIST 0xDEu
#define XCP_CC_START_STOP_SYNCH 0xDDu
#define XCP_CC_GET_DAQ_CLOCK 0xDCu
#define XCP_CC_GET_DAQ_PROCESSOR_INFO 0xDAu
#define XCP_CC_GET_DAQ_RESOLUTION_INFO 0xD9u
#define XCP_CC_GET_DAQ_EVENT_INFO 0xD7u
#define XCP_CC_FREE_DAQ 0xD6u
#define XCP_CC_ALLOC_DAQ 0xD5u
#define XCP_CC_ALLOC_ODT 0xD4u
#define XCP_CC_ALLOC_ODT_ENTRY 0xD3u

#define XCP_OK 0x00u
#define XCP_ERR_CMD_SYNCH 0x00u
#define XCP_ERR_DAQ_ACTIVE 0x11u
#define XCP_ERR_CMD_UNKNOWN 0x20u
#define XCP_ERR_CMD_SYNTAX 0x21u
#define XCP_ERR_OUT_OF_RANGE 0x22u
#define XCP_ERR_WRITE_PROTECTED 0x23u
#define XCP_ERR_ACCESS_DENIED 0x24u
#define XCP_ERR_PAGE_NOT_VALID 0x26u
#define XCP_ERR_MODE_NOT_VALID 0x27u
#define XCP_ERR_SEGMENT_NOT_VALID 0x28u
#define XCP_ERR_SEQUENCE 0x29u
#define XCP_ERR_DAQ_CONFIG 0x2Au
#define XCP_ERR_MEMORY_OVERFLOW 0x30u

#define XCP_EV_DAQ_OVERLOAD 0x06u

#define XCP_MAX_CTO 64u
#define XCP_DTO_SHIFT 6u
#define XCP_MAX_DTO 64u
#define XCP_PROTOCOL_VERSION 1u
#define XCP_TRANSPORT_VERSION 1u
#define XCP_DRIVER_VERSION 0x10u
#define XCP_RESOURCES 0x05u
#define XCP_COMM_MODE_BASIC 0x80u
#define XCP_SESSION_DAQ_RUNNING 0x40u
#define XCP_CONNECT_MODE_USER 0x01u
#define XCP_PAD_BYTE 0x00u
#define XCP_UPLOAD_MAX 63u
#define XCP_DOWNLOAD_MAX 62u

#define XCP_PAGE_MODE_ECU 0x01u
#define XCP_PAGE_MODE_XCP 0x02u
#define XCP_PAGE_MODE_ALL 0x80u

#define XCP_EXT_SLAVE 0xFFu
#define XCP_GET_ID_MODE_UPLOAD 0x00u

#define XCP_DAQ_LISTS_MAX 4u
#define XCP_ODTS_MAX 16u
#define XCP_ENTRIES_MAX 64u
#define XCP_TIMESTAMP_SIZE 4u
#define XCP_ODT_PAYLOAD_MAX 63u
#define XCP_ODT_ENTRY_SIZE_MAX 59u
#define XCP_DTO_QUEUE_LEN 16u
#define XCP_DAQ_PROPERTIES 0x93u
#define XCP_DAQ_KEY_BYTE 0x00u
#define XCP_TIMESTAMP_MODE 0x64u
#define XCP_TIMESTAMP_TICKS 1u
#define XCP_GRANULARITY_DAQ 1u

#define XCP_EVENT_1MS 0u
#define XCP_EVENT_CHANNELS 1u
#define XCP_EVENT_PROPERTIES 0x84u
#define XCP_EVENT_CYCLE 1u
#define XCP_EVENT_TIME_UNIT 6u
#define XCP_EVENT_PRIORITY 0u
#define XCP_EVENT_NAME_LENGTH 3u

#define XCP_DAQ_MODE_SELECTED 0x01u
#define XCP_DAQ_MODE_TIMESTAMP 0x10u
#define XCP_DAQ_MODE_RUNNING 0x40u
#define XCP_START_STOP_STOP 0u
#define XCP_START_STOP_START 1u
#define XCP_START_STOP_SELECT 2u
#define XCP_SYNCH_STOP_ALL 0u
#define XCP_SYNCH_START_SELECTED 1u
#define XCP_SYNCH_STOP_SELECTED 2u

#define XCP_ALLOC_FREE 0u
#define XCP_ALLOC_DAQ 1u
#define XCP_ALLOC_ODT 2u
#define XCP_ALLOC_ENTRY 3u
#define XCP_NONE 0xFFu
#define XCP_EVENT_NONE 0xFFFFu

#define XCP_E_NULL (-1)
#define XCP_APP_NOT_SUPPORTED (-1)

/** @brief The slave's configuration (XcpConfig). */
typedef struct {
    uint8_t cal_segments; /**< calibration segments of the application */
} xcp_config_t;

/** @brief The slave's state (XcpSlave): the session, the DAQ pool, the response, the DTO queue. */
typedef struct {
    uint32_t mta_addr;                         /**< the memory transfer address */
    uint32_t clock;                            /**< the last timestamp xcp_event was given */
    uint32_t entry_addr[XCP_ENTRIES_MAX];      /**< ODT entries' addresses */
    uint16_t list_event[XCP_DAQ_LISTS_MAX];    /**< XCP_EVENT_NONE before SET_DAQ_LIST_MODE */
    uint16_t overload_count;                   /**< list samples dropped (saturating) */
    uint16_t read_errors;                      /**< entries the application could not read while sampling */
    uint8_t connected;
    uint8_t mta_ext;
    uint8_t cal_segments;
    uint8_t alloc;                             /**< XCP_ALLOC_* */
    uint8_t daq_count;
    uint8_t odt_count;
    uint8_t entry_count;
    uint8_t ptr_daq;                           /**< the DAQ pointer: list, absolute ODT (XCP_NONE: none), entry */
    uint8_t ptr_odt;
    uint8_t ptr_entry;
    uint8_t list_first_odt[XCP_DAQ_LISTS_MAX];
    uint8_t list_odts[XCP_DAQ_LISTS_MAX];
    uint8_t list_mode[XCP_DAQ_LISTS_MAX];      /**< GET_DAQ_LIST_MODE's current mode */
    uint8_t list_prescaler[XCP_DAQ_LISTS_MAX];
    uint8_t list_count[XCP_DAQ_LISTS_MAX];     /**< events since the list's last sample */
    uint8_t list_priority[XCP_DAQ_LISTS_MAX];
    uint8_t odt_first_entry[XCP_ODTS_MAX];
    uint8_t odt_entries[XCP_ODTS_MAX];
    uint8_t entry_ext[XCP_ENTRIES_MAX];
    uint8_t entry_size[XCP_ENTRIES_MAX];       /**< 0: not written yet */
    uint8_t resp[XCP_MAX_CTO];
    uint8_t resp_len;                          /**< 0: no response pending */
    uint8_t overload_pending;                  /**< 1: EV_DAQ_OVERLOAD to send */
    uint8_t q_head;
    uint8_t q_count;
    uint8_t dto_len[XCP_DTO_QUEUE_LEN];
    uint8_t dto[XCP_DTO_QUEUE_LEN << XCP_DTO_SHIFT]; /**< frame k at dto[k << XCP_DTO_SHIFT] */
} xcp_slave_t;

/**
 * @brief What the slave calls of the application (XcpApp): ctx is passed back to each.
 *
 * read: 1 after copying n bytes at addr/ext into out, 0 when they cannot be read. write: 1 after
 * writing data[0..n) at addr/ext, 0 when they cannot be written. set_cal_page: an error code
 * (XCP_OK) for one segment, mode the ECU and/or XCP bits. get_cal_page: the page, or
 * XCP_APP_NOT_SUPPORTED. copy_cal_page: an error code. get_id: the length of the identification
 * of id_type (0: none) and its address and extension in *addr, *ext.
 */
typedef struct {
    void *ctx;
    uint8_t (*read)(void *ctx, uint32_t addr, uint8_t ext, uint32_t n, uint8_t *out);
    uint8_t (*write)(void *ctx, uint32_t addr, uint8_t ext, const uint8_t *data, uint32_t n);
    uint8_t (*set_cal_page)(void *ctx, uint8_t segment, uint8_t page, uint8_t mode);
    int32_t (*get_cal_page)(void *ctx, uint8_t segment, uint8_t mode);
    uint8_t (*copy_cal_page)(void *ctx, uint8_t src_segment, uint8_t src_page, uint8_t dst_segment,
                             uint8_t dst_page);
    uint32_t (*get_id)(void *ctx, uint8_t id_type, uint32_t *addr, uint8_t *ext);
} xcp_app_t;

/** @brief Power-on: disconnected, no DAQ lists, nothing to send. XCP_OK; XCP_E_NULL for NULL. */
int32_t xcp_init(xcp_slave_t *slave, const xcp_config_t *cfg);

/**
 * @brief Handle the command in data[0..n) (padding included) and keep its answer for
 *        xcp_tx_frame(); none before CONNECT.
 * @return the answer's length, 0 for none (and for a NULL pointer).
 */
uint32_t xcp_rx_frame(xcp_slave_t *slave, const xcp_app_t *app, const uint8_t *data, uint32_t n);

/** @brief One run of event channel event at timestamp: the due lists sampled into DTOs. */
void xcp_event(xcp_slave_t *slave, const xcp_app_t *app, uint16_t event, uint32_t timestamp);

/**
 * @brief The next frame into out[0..64): the pending answer, EV_DAQ_OVERLOAD, the oldest DTO.
 * @return its length padded to a CAN FD length, 0 for nothing (and for NULL).
 */
uint32_t xcp_tx_frame(xcp_slave_t *slave, uint8_t *out);

#ifdef __cplusplus
}
#endif

#endif /* FIRMWARE_C_XCP_H */
