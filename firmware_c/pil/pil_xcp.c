/**
 * @file pil_xcp.c
 * @brief Processor-in-the-loop harness of the XCP slave (not part of the firmware): the host
 *        (tests/test_xcp_twin.py) calls pil_xcp_init() (the test application and the slave on
 *        pil_xcp_cfg), writes a frame into pil_xcp_data[0..pil_xcp_len) and calls pil_xcp_rx(),
 *        sets pil_xcp_event/pil_xcp_timestamp and calls pil_xcp_event_run(), or calls
 *        pil_xcp_tx() and reads pil_xcp_out[0..pil_xcp_ret); the return values in pil_xcp_ret,
 *        the state in pil_xcp_slave and pil_xcp_app.
 */
#include "test/xcp_test_app.h"
#include "xcp.h"

#define PIL_XCP_FRAME_MAX 72u /* a frame, and room to pass a wrong length */

/* retain: the linker collects unreferenced sections, and nothing in the image calls these */
__attribute__((used, retain)) void pil_xcp_init(void);
__attribute__((used, retain)) void pil_xcp_rx(void);
__attribute__((used, retain)) void pil_xcp_event_run(void);
__attribute__((used, retain)) void pil_xcp_tx(void);

xcp_slave_t pil_xcp_slave;
xcp_test_app_t pil_xcp_app;
xcp_config_t pil_xcp_cfg;
uint8_t pil_xcp_data[PIL_XCP_FRAME_MAX];
uint32_t pil_xcp_len;
uint8_t pil_xcp_out[XCP_MAX_CTO];
uint32_t pil_xcp_event;
uint32_t pil_xcp_timestamp;
int32_t pil_xcp_ret;

static void pil_xcp_table(xcp_app_t *table)
{
    xcp_test_app_bind(table, &pil_xcp_app); /* assigned, not initialised: no .rodata template */
}

void pil_xcp_init(void)
{
    xcp_test_app_init(&pil_xcp_app);
    pil_xcp_ret = xcp_init(&pil_xcp_slave, &pil_xcp_cfg);
}

void pil_xcp_rx(void)
{
    xcp_app_t table;
    uint32_t n = (pil_xcp_len < PIL_XCP_FRAME_MAX) ? pil_xcp_len : PIL_XCP_FRAME_MAX;
    pil_xcp_table(&table);
    pil_xcp_ret = (int32_t)xcp_rx_frame(&pil_xcp_slave, &table, pil_xcp_data, n);
}

void pil_xcp_event_run(void)
{
    xcp_app_t table;
    pil_xcp_table(&table);
    xcp_event(&pil_xcp_slave, &table, (uint16_t)pil_xcp_event, pil_xcp_timestamp);
    pil_xcp_ret = 0;
}

void pil_xcp_tx(void)
{
    pil_xcp_ret = (int32_t)xcp_tx_frame(&pil_xcp_slave, pil_xcp_out);
}
