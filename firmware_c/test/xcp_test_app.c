/**
 * @file xcp_test_app.c
 * @brief The XCP slave's test application (twin of tests/xcp_app.py; every symbol is prefixed
 *        xcp_test_app so that the Cortex-M4 image counts it with the harness, not the firmware).
 */
#include "xcp_test_app.h"

#include <stddef.h>

#define XCP_TEST_APP_PAGE_WORKING 0u
#define XCP_TEST_APP_PAGE_REFERENCE 1u
#define XCP_TEST_APP_ID_TYPE_ASAM_NAME 1u

void xcp_test_app_init(xcp_test_app_t *app)
{
    uint32_t i;
    uint8_t *id = &app->ram[XCP_TEST_APP_ID_ADDR - XCP_TEST_APP_RAM_BASE];
    for (i = 0u; i < XCP_TEST_APP_RAM_SIZE; i++) {
        app->ram[i] = 0u;
    }
    id[0] = 0x78u; /* "xcptest" */
    id[1] = 0x63u;
    id[2] = 0x70u;
    id[3] = 0x74u;
    id[4] = 0x65u;
    id[5] = 0x73u;
    id[6] = 0x74u;
    for (i = 0u; i < XCP_TEST_APP_CAL_SIZE; i++) {
        app->reference[i] = (uint8_t)((i * 7u + 3u) & 0xFFu);
        app->working[i] = app->reference[i];
    }
    app->ecu_page = XCP_TEST_APP_PAGE_WORKING;
    app->xcp_page = XCP_TEST_APP_PAGE_WORKING;
}

/* The bytes at addr/ext: the RAM, the page XCP accesses, or NULL. */
static uint8_t *xcp_test_app_where(xcp_test_app_t *app, uint32_t addr, uint8_t ext, uint32_t n)
{
    if (ext != 0u) {
        return NULL;
    }
    if ((addr >= XCP_TEST_APP_RAM_BASE) && (n <= XCP_TEST_APP_RAM_SIZE) &&
        ((addr - XCP_TEST_APP_RAM_BASE) <= (XCP_TEST_APP_RAM_SIZE - n))) {
        return &app->ram[addr - XCP_TEST_APP_RAM_BASE];
    }
    if ((addr >= XCP_TEST_APP_CAL_BASE) && (n <= XCP_TEST_APP_CAL_SIZE) &&
        ((addr - XCP_TEST_APP_CAL_BASE) <= (XCP_TEST_APP_CAL_SIZE - n))) {
        uint8_t *page = (app->xcp_page == XCP_TEST_APP_PAGE_WORKING) ? app->working : app->reference;
        return &page[addr - XCP_TEST_APP_CAL_BASE];
    }
    return NULL;
}

static uint8_t xcp_test_app_read(void *ctx, uint32_t addr, uint8_t ext, uint32_t n, uint8_t *out)
{
    const uint8_t *src = xcp_test_app_where((xcp_test_app_t *)ctx, addr, ext, n);
    uint32_t i;
    if (src == NULL) {
        return 0u;
    }
    for (i = 0u; i < n; i++) {
        out[i] = src[i];
    }
    return 1u;
}

static uint8_t xcp_test_app_write(void *ctx, uint32_t addr, uint8_t ext, const uint8_t *data, uint32_t n)
{
    xcp_test_app_t *app = (xcp_test_app_t *)ctx;
    uint8_t *dst = xcp_test_app_where(app, addr, ext, n);
    uint32_t i;
    if ((dst == NULL) || ((dst >= app->reference) && (dst < &app->reference[XCP_TEST_APP_CAL_SIZE]))) {
        return 0u;
    }
    for (i = 0u; i < n; i++) {
        dst[i] = data[i];
    }
    return 1u;
}

static uint8_t xcp_test_app_set_cal_page(void *ctx, uint8_t segment, uint8_t page, uint8_t mode)
{
    xcp_test_app_t *app = (xcp_test_app_t *)ctx;
    (void)segment;
    if (page > XCP_TEST_APP_PAGE_REFERENCE) {
        return XCP_ERR_PAGE_NOT_VALID;
    }
    if ((mode & XCP_PAGE_MODE_ECU) != 0u) {
        app->ecu_page = page;
    }
    if ((mode & XCP_PAGE_MODE_XCP) != 0u) {
        app->xcp_page = page;
    }
    return XCP_OK;
}

static int32_t xcp_test_app_get_cal_page(void *ctx, uint8_t segment, uint8_t mode)
{
    const xcp_test_app_t *app = (const xcp_test_app_t *)ctx;
    (void)segment;
    return (mode == XCP_PAGE_MODE_ECU) ? (int32_t)app->ecu_page : (int32_t)app->xcp_page;
}

static uint8_t xcp_test_app_copy_cal_page(void *ctx, uint8_t src_segment, uint8_t src_page, uint8_t dst_segment,
                                          uint8_t dst_page)
{
    xcp_test_app_t *app = (xcp_test_app_t *)ctx;
    uint32_t i;
    (void)src_segment;
    (void)dst_segment;
    if ((src_page > XCP_TEST_APP_PAGE_REFERENCE) || (dst_page > XCP_TEST_APP_PAGE_REFERENCE)) {
        return XCP_ERR_PAGE_NOT_VALID;
    }
    if (dst_page != XCP_TEST_APP_PAGE_WORKING) {
        return XCP_ERR_WRITE_PROTECTED;
    }
    if (src_page == XCP_TEST_APP_PAGE_REFERENCE) {
        for (i = 0u; i < XCP_TEST_APP_CAL_SIZE; i++) {
            app->working[i] = app->reference[i];
        }
    }
    return XCP_OK;
}

static uint32_t xcp_test_app_get_id(void *ctx, uint8_t id_type, uint32_t *addr, uint8_t *ext)
{
    (void)ctx;
    if (id_type != XCP_TEST_APP_ID_TYPE_ASAM_NAME) {
        return 0u;
    }
    *addr = XCP_TEST_APP_ID_ADDR;
    *ext = 0u;
    return XCP_TEST_APP_ID_LENGTH;
}

void xcp_test_app_bind(xcp_app_t *table, xcp_test_app_t *app)
{
    table->ctx = app;
    table->read = xcp_test_app_read;
    table->write = xcp_test_app_write;
    table->set_cal_page = xcp_test_app_set_cal_page;
    table->get_cal_page = xcp_test_app_get_cal_page;
    table->copy_cal_page = xcp_test_app_copy_cal_page;
    table->get_id = xcp_test_app_get_id;
}
