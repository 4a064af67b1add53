/**
 * @file xcp_app.c
 * @brief The ECU's side of the XCP slave (twin of hil/twin/xcp_memory.py PyXcpApp).
 */
#include "xcp_app.h"

const xcp_run_t XCP_STATE_RUNS[XCP_STATE_NUM_RUNS] = XCP_STATE_RUNS_INIT;

const uint8_t XCP_APP_A2L_NAME[XCP_APP_A2L_NAME_LENGTH + 1u] = XCP_ID_A2L_NAME;

#define XCP_APP_OBJ_NONE 0u
#define XCP_APP_OBJ_STATE 1u
#define XCP_APP_OBJ_SEGMENT 2u
#define XCP_APP_OBJ_WORKING 3u

static void copy_bytes(uint8_t *dst, const uint8_t *src, uint32_t n)
{
    uint32_t i;
    for (i = 0u; i < n; i++) {
        dst[i] = src[i];
    }
}

/* The object holding [addr, addr + n), its offset in *offset. */
static uint32_t object_of(uint32_t addr, uint32_t n, uint32_t *offset)
{
    const uint32_t cal_size = (uint32_t)sizeof(ecu_cal_t);
    const uint32_t state_size = XCP_STATE_RUNS[XCP_STATE_NUM_RUNS - 1u].target_offset +
                                XCP_STATE_RUNS[XCP_STATE_NUM_RUNS - 1u].length;
    uint32_t kind = XCP_APP_OBJ_NONE;
    if ((addr >= ECU_STATE_ADDR) && (n <= state_size) && ((addr - ECU_STATE_ADDR) <= (state_size - n))) {
        kind = XCP_APP_OBJ_STATE;
        *offset = addr - ECU_STATE_ADDR;
    } else if ((addr >= ECU_CAL_REF_ADDR) && (n <= cal_size) && ((addr - ECU_CAL_REF_ADDR) <= (cal_size - n))) {
        kind = XCP_APP_OBJ_SEGMENT;
        *offset = addr - ECU_CAL_REF_ADDR;
    } else if ((addr >= ECU_CAL_WORK_ADDR) && (n <= cal_size) && ((addr - ECU_CAL_WORK_ADDR) <= (cal_size - n))) {
        kind = XCP_APP_OBJ_WORKING;
        *offset = addr - ECU_CAL_WORK_ADDR;
    } else {
        kind = XCP_APP_OBJ_NONE;
    }
    return kind;
}

/* True when every byte of the state's [offset, offset + n) is in a run. */
static bool state_readable(uint32_t offset, uint32_t n)
{
    uint32_t at = offset;
    const uint32_t end = offset + n;
    uint32_t i;
    for (i = 0u; (i < XCP_STATE_NUM_RUNS) && (at < end); i++) {
        const xcp_run_t *run = &XCP_STATE_RUNS[i];
        if ((at >= run->target_offset) && (at < run->target_offset + run->length)) {
            const uint32_t run_end = run->target_offset + run->length;
            at = (end < run_end) ? end : run_end;
        }
    }
    return at == end;
}

static void state_read(const ecu_state_t *state, uint32_t offset, uint32_t n, uint8_t *out)
{
    const uint8_t *base = (const uint8_t *)state;
    uint32_t at = offset;
    const uint32_t end = offset + n;
    uint32_t i;
    for (i = 0u; (i < XCP_STATE_NUM_RUNS) && (at < end); i++) {
        const xcp_run_t *run = &XCP_STATE_RUNS[i];
        const uint32_t run_end = run->target_offset + run->length;
        if ((at >= run->target_offset) && (at < run_end)) {
            const uint32_t stop = (end < run_end) ? end : run_end;
            copy_bytes(&out[at - offset], &base[run->offset + (at - run->target_offset)], stop - at);
            at = stop;
        }
    }
}

void xcp_app_init(xcp_app_ctx_t *ctx, const ecu_state_t *state, const ecu_cal_t *reference, ecu_cal_t *working)
{
    if ((ctx != NULL) && (state != NULL) && (reference != NULL) && (working != NULL)) {
        ctx->state = state;
        ctx->reference = reference;
        ctx->working = working;
        ctx->ecu_page = (uint8_t)XCP_CAL_PAGE_REFERENCE;
        ctx->xcp_page = (uint8_t)XCP_CAL_PAGE_REFERENCE;
        ctx->cal_pending = 0u;
        copy_bytes((uint8_t *)working, (const uint8_t *)reference, (uint32_t)sizeof(ecu_cal_t));
    }
}

uint8_t xcp_app_read(void *ctx, uint32_t addr, uint8_t ext, uint32_t n, uint8_t *out)
{
    const xcp_app_ctx_t *app = (const xcp_app_ctx_t *)ctx;
    uint32_t offset = 0u;
    const uint32_t kind = (ext == XCP_ADDR_EXT) ? object_of(addr, n, &offset) : XCP_APP_OBJ_NONE;
    uint8_t ok = 1u;
    if ((app == NULL) || (out == NULL)) {
        ok = 0u;
    } else if (ext == XCP_ADDR_EXT_ID) {
        ok = ((n <= XCP_APP_A2L_NAME_LENGTH) && (addr <= (XCP_APP_A2L_NAME_LENGTH - n))) ? 1u : 0u;
        if (ok != 0u) {
            copy_bytes(out, &XCP_APP_A2L_NAME[addr], n);
        }
    } else if (kind == XCP_APP_OBJ_NONE) {
        ok = 0u;
    } else if (kind == XCP_APP_OBJ_STATE) {
        ok = state_readable(offset, n) ? 1u : 0u;
        if (ok != 0u) {
            state_read(app->state, offset, n, out);
        }
    } else if ((kind == XCP_APP_OBJ_SEGMENT) && (app->xcp_page == (uint8_t)XCP_CAL_PAGE_REFERENCE)) {
        copy_bytes(out, (const uint8_t *)app->reference + offset, n);
    } else {
        copy_bytes(out, (const uint8_t *)app->working + offset, n);
    }
    return ok;
}

uint8_t xcp_app_write(void *ctx, uint32_t addr, uint8_t ext, const uint8_t *data, uint32_t n)
{
    xcp_app_ctx_t *app = (xcp_app_ctx_t *)ctx;
    uint32_t offset = 0u;
    const uint32_t kind = (ext == XCP_ADDR_EXT) ? object_of(addr, n, &offset) : XCP_APP_OBJ_NONE;
    uint8_t ok = 0u;
    if ((app != NULL) && (data != NULL) &&
        ((kind == XCP_APP_OBJ_WORKING) ||
         ((kind == XCP_APP_OBJ_SEGMENT) && (app->xcp_page == (uint8_t)XCP_CAL_PAGE_WORKING)))) {
        copy_bytes((uint8_t *)app->working + offset, data, n);
        if (app->ecu_page == (uint8_t)XCP_CAL_PAGE_WORKING) {
            app->cal_pending = 1u;
        }
        ok = 1u;
    }
    return ok;
}

uint32_t xcp_app_get_id(void *ctx, uint8_t id_type, uint32_t *addr, uint8_t *ext)
{
    uint32_t length = 0u;
    if ((ctx != NULL) && (addr != NULL) && (ext != NULL) && (id_type == XCP_ID_TYPE_A2L_NAME)) {
        *addr = 0u;
        *ext = (uint8_t)XCP_ADDR_EXT_ID;
        length = XCP_APP_A2L_NAME_LENGTH;
    }
    return length;
}

uint8_t xcp_app_set_cal_page(void *ctx, uint8_t segment, uint8_t page, uint8_t mode)
{
    xcp_app_ctx_t *app = (xcp_app_ctx_t *)ctx;
    uint8_t err = XCP_OK;
    if ((mode & (uint8_t)~(XCP_PAGE_MODE_ECU | XCP_PAGE_MODE_XCP | XCP_PAGE_MODE_ALL)) != 0u) {
        err = XCP_ERR_MODE_NOT_VALID;
    } else if (((mode & XCP_PAGE_MODE_ALL) == 0u) && (segment >= XCP_CAL_NUM_SEGMENTS)) {
        err = XCP_ERR_SEGMENT_NOT_VALID;
    } else if ((page != XCP_CAL_PAGE_REFERENCE) && (page != XCP_CAL_PAGE_WORKING)) {
        err = XCP_ERR_PAGE_NOT_VALID;
    } else if (app != NULL) {
        if (((mode & XCP_PAGE_MODE_ECU) != 0u) && (app->ecu_page != page)) {
            app->ecu_page = page;
            app->cal_pending = 1u;
        }
        if ((mode & XCP_PAGE_MODE_XCP) != 0u) {
            app->xcp_page = page;
        }
    } else {
        err = XCP_ERR_SEGMENT_NOT_VALID;
    }
    return err;
}

int32_t xcp_app_get_cal_page(void *ctx, uint8_t segment, uint8_t mode)
{
    const xcp_app_ctx_t *app = (const xcp_app_ctx_t *)ctx;
    int32_t page = -1;
    if ((app != NULL) && (segment == XCP_CAL_SEGMENT)) {
        if (mode == XCP_PAGE_MODE_ECU) {
            page = (int32_t)app->ecu_page;
        } else if (mode == XCP_PAGE_MODE_XCP) {
            page = (int32_t)app->xcp_page;
        } else {
            page = -1;
        }
    }
    return page;
}

uint8_t xcp_app_copy_cal_page(void *ctx, uint8_t src_segment, uint8_t src_page, uint8_t dst_segment,
                              uint8_t dst_page)
{
    xcp_app_ctx_t *app = (xcp_app_ctx_t *)ctx;
    uint8_t err = XCP_OK;
    if ((app == NULL) || (src_segment != XCP_CAL_SEGMENT) || (dst_segment != XCP_CAL_SEGMENT)) {
        err = XCP_ERR_SEGMENT_NOT_VALID;
    } else if ((src_page != XCP_CAL_PAGE_REFERENCE) && (src_page != XCP_CAL_PAGE_WORKING)) {
        err = XCP_ERR_PAGE_NOT_VALID;
    } else if (dst_page == XCP_CAL_PAGE_REFERENCE) {
        err = XCP_ERR_WRITE_PROTECTED;
    } else if (dst_page != XCP_CAL_PAGE_WORKING) {
        err = XCP_ERR_PAGE_NOT_VALID;
    } else if (src_page == XCP_CAL_PAGE_REFERENCE) {
        copy_bytes((uint8_t *)app->working, (const uint8_t *)app->reference, (uint32_t)sizeof(ecu_cal_t));
        if (app->ecu_page == (uint8_t)XCP_CAL_PAGE_WORKING) {
            app->cal_pending = 1u;
        }
    } else {
        err = XCP_OK;
    }
    return err;
}

const ecu_cal_t *xcp_app_ecu_cal(const xcp_app_ctx_t *ctx)
{
    const ecu_cal_t *cal = NULL;
    if (ctx != NULL) {
        cal = (ctx->ecu_page == (uint8_t)XCP_CAL_PAGE_WORKING) ? ctx->working : ctx->reference;
    }
    return cal;
}

const ecu_cal_t *xcp_app_take_calibration(xcp_app_ctx_t *ctx)
{
    const ecu_cal_t *cal = NULL;
    if ((ctx != NULL) && (ctx->cal_pending != 0u)) {
        ctx->cal_pending = 0u;
        cal = xcp_app_ecu_cal(ctx);
    }
    return cal;
}

void xcp_app_calibration_refused(xcp_app_ctx_t *ctx)
{
    if ((ctx != NULL) && (ctx->state != NULL)) {
        ctx->ecu_page = (ctx->state->cal == ctx->working) ? (uint8_t)XCP_CAL_PAGE_WORKING
                                                           : (uint8_t)XCP_CAL_PAGE_REFERENCE;
    }
}
