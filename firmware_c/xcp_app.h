/**
 * @file xcp_app.h
 * @brief The ECU's side of the XCP slave: its memory by XCP address, and the calibration pages
 *        (twin of hil/twin/xcp_memory.py PyXcpApp, the Python firmware's image; the map is
 *        firmware_py/xcp_map.py, generated here as xcp_map.h).
 *
 * An XCP address (extension XCP_ADDR_EXT) is looked up by object, bounds-checked, and turned into
 * a pointer into the caller's objects: ECU_STATE_ADDR the ECU state (read only, and only its
 * ranges without a pointer, XCP_STATE_RUNS), ECU_CAL_REF_ADDR the calibration segment (the page
 * selected for XCP access: the reference block, read only, or the working page), ECU_CAL_WORK_ADDR
 * the working page (read and write); extension XCP_ADDR_EXT_ID from 0 the identification of GET_ID
 * (the A2L file's name). An access lies within one object. On the Cortex-M4 the
 * objects are at those addresses (the linker script's .xcp_ram and .ecu_cal), so the pointer is
 * the address; the host library maps the target's addresses and offsets onto its own objects.
 * Nothing is allocated: the context is the caller's.
 */
#ifndef FIRMWARE_C_XCP_APP_H
#define FIRMWARE_C_XCP_APP_H

#include "fw_types.h"
#include "xcp.h"
#include "xcp_map.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The page calls' mode bits and error codes are the slave's (xcp.h: XCP_PAGE_MODE_*, XCP_ERR_*). */

/** @brief One readable range of ecu_state_t: its target offset, its offset in this build, its length. */
typedef struct {
    uint32_t target_offset;
    uint32_t offset;
    uint32_t length;
} xcp_run_t;

/** @brief The ranges of ecu_state_t that XCP reads (XCP_STATE_RUNS_INIT). */
extern const xcp_run_t XCP_STATE_RUNS[XCP_STATE_NUM_RUNS];

/** @brief The identification of GET_ID type 1: the A2L file's name (its NUL not part of it). */
#define XCP_APP_A2L_NAME_LENGTH ((uint32_t)(sizeof(XCP_ID_A2L_NAME) - 1u))
extern const uint8_t XCP_APP_A2L_NAME[XCP_APP_A2L_NAME_LENGTH + 1u];

/** @brief The app's context: the caller's objects and the pages selected. */
typedef struct {
    const ecu_state_t *state;
    const ecu_cal_t *reference; /* the flash block (ECU_CAL) */
    ecu_cal_t *working;         /* its RAM copy */
    uint8_t ecu_page;           /* XCP_CAL_PAGE_*: the page the ECU is to run on */
    uint8_t xcp_page;           /* the page the calibration segment's addresses reach */
    uint8_t cal_pending;        /* 1: the ECU's page was switched or the working page it runs on written */
} xcp_app_ctx_t;

/** @brief Both pages the reference, the working page a copy of it (nothing for a NULL pointer). */
void xcp_app_init(xcp_app_ctx_t *ctx, const ecu_state_t *state, const ecu_cal_t *reference, ecu_cal_t *working);

/* The functions below have the signatures of the XCP slave's application table (xcp_app_t of
 * xcp.h: ctx is an xcp_app_ctx_t), so the table takes them as they are. */

/** @brief out[0..n) = the n bytes at addr (extension ext): 1, or 0 (nothing written) when not readable. */
uint8_t xcp_app_read(void *ctx, uint32_t addr, uint8_t ext, uint32_t n, uint8_t *out);

/** @brief The n bytes at addr = data[0..n): 1, or 0 (nothing written) when not writable. */
uint8_t xcp_app_write(void *ctx, uint32_t addr, uint8_t ext, const uint8_t *data, uint32_t n);

/** @brief SET_CAL_PAGE: XCP_OK or the XCP error (nothing changed). */
uint8_t xcp_app_set_cal_page(void *ctx, uint8_t segment, uint8_t page, uint8_t mode);

/** @brief GET_CAL_PAGE: the page for mode (XCP_PAGE_MODE_ECU or _XCP), or -1. */
int32_t xcp_app_get_cal_page(void *ctx, uint8_t segment, uint8_t mode);

/** @brief COPY_CAL_PAGE, into the working page only: XCP_OK or the XCP error. */
uint8_t xcp_app_copy_cal_page(void *ctx, uint8_t src_segment, uint8_t src_page, uint8_t dst_segment,
                              uint8_t dst_page);

/** @brief GET_ID: the length of the identification of id_type (XCP_ID_TYPE_A2L_NAME: XCP_ID_A2L_NAME,
 *         at *addr 0 in extension XCP_ADDR_EXT_ID), 0 for any other type. */
uint32_t xcp_app_get_id(void *ctx, uint8_t id_type, uint32_t *addr, uint8_t *ext);

/** @brief The block of the page the ECU is to run on (ecu_page). */
const ecu_cal_t *xcp_app_ecu_cal(const xcp_app_ctx_t *ctx);

/**
 * @brief The 1 ms task's live calibration, before ecu_step: the block to hand ecu_calibrate when
 *        the ECU's page was switched (SET_CAL_PAGE with the ECU mode to another page), or written
 *        while the ECU runs on it (DOWNLOAD into the working page, COPY_CAL_PAGE onto it), since the
 *        last call; NULL when nothing changed (and for NULL). Clears the pending flag.
 */
const ecu_cal_t *xcp_app_take_calibration(xcp_app_ctx_t *ctx);

/**
 * @brief ecu_calibrate refused the block xcp_app_take_calibration gave: the ECU's page is again the
 *        one the state runs on (state->cal), so GET_CAL_PAGE tells the truth (nothing for NULL).
 */
void xcp_app_calibration_refused(xcp_app_ctx_t *ctx);

#ifdef __cplusplus
}
#endif

#endif /* FIRMWARE_C_XCP_APP_H */
