/**
 * @file xcp_test_app.h
 * @brief The XCP slave's test application (not part of the firmware; twin of tests/xcp_app.py):
 *        4 KiB of RAM at XCP_TEST_APP_RAM_BASE and one calibration segment of two pages at
 *        XCP_TEST_APP_CAL_BASE (page 0 working, page 1 the read-only reference).
 */
#ifndef FIRMWARE_C_TEST_XCP_TEST_APP_H
#define FIRMWARE_C_TEST_XCP_TEST_APP_H

#include <stdint.h>

#include "xcp.h"

#define XCP_TEST_APP_RAM_BASE 0x20000000u
#define XCP_TEST_APP_RAM_SIZE 4096u
#define XCP_TEST_APP_CAL_BASE 0x10000000u
#define XCP_TEST_APP_CAL_SIZE 256u
#define XCP_TEST_APP_ID_ADDR (XCP_TEST_APP_RAM_BASE + 0xF00u)
#define XCP_TEST_APP_ID_LENGTH 7u

typedef struct {
    uint8_t ram[XCP_TEST_APP_RAM_SIZE];
    uint8_t working[XCP_TEST_APP_CAL_SIZE];
    uint8_t reference[XCP_TEST_APP_CAL_SIZE];
    uint8_t ecu_page;
    uint8_t xcp_page;
} xcp_test_app_t;

/** @brief RAM zero but for the identification, both pages the reference pattern, page 0 chosen. */
void xcp_test_app_init(xcp_test_app_t *app);

/** @brief Fill table with the test application's functions on app. */
void xcp_test_app_bind(xcp_app_t *table, xcp_test_app_t *app);

#endif /* FIRMWARE_C_TEST_XCP_TEST_APP_H */
