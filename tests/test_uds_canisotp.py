"""The firmware's diagnostic stack driven by udsoncan over can-isotp on a python-can virtual bus, as
udsoncan's documentation sets it up (``PythonIsoTpConnection`` on an ``isotp.CanStack``): the ISO-TP
endpoint, the UDS server, the identifiers and the fault memory in a 1 ms loop of their own, as a
task would run them."""

from __future__ import annotations

import struct
import threading
import uuid

import can
import isotp
import udsoncan
from uds_server import CURRENTS_MA, REQ, RESP, server
from udsoncan.client import Client
from udsoncan.connections import PythonIsoTpConnection

from firmware_py import dem as dm
from firmware_py import uds as u


def test_udsoncan_over_can_isotp_reads_writes_and_clears():
    channel = f"uds-{uuid.uuid4().hex}"
    stop = threading.Event()
    t = threading.Thread(target=server, args=(channel, stop))
    t.start()
    bus = can.Bus(interface="virtual", channel=channel, fd=True)
    addr = isotp.Address(isotp.AddressingMode.Normal_11bits, txid=REQ, rxid=RESP)
    params = {"tx_data_length": 64, "can_fd": True, "bitrate_switch": True, "tx_padding": 0xCC}
    conn = PythonIsoTpConnection(isotp.CanStack(bus=bus, address=addr, params=params))
    cfg = dict(udsoncan.configs.default_client_config)
    cfg["data_identifiers"] = {0x0101: ">HHHH", 0xF190: udsoncan.AsciiCodec(17)}
    cfg["security_algo"] = lambda level, seed, params=None: struct.pack(
        ">I", u.uds_key_of_seed(int.from_bytes(seed, "big"))
    )
    try:
        with Client(conn, config=cfg, request_timeout=2) as c:
            assert c.read_data_by_identifier_first(0x0101) == CURRENTS_MA
            c.change_session(3)
            c.unlock_security_access(1)
            c.write_data_by_identifier(0xF190, "WDB1234561A000001")
            assert c.read_data_by_identifier_first(0xF190) == "WDB1234561A000001"
            dtcs = c.get_dtc_by_status_mask(dm.DEM_UDS_STATUS_CDTC).service_data.dtcs
            assert [x.id for x in dtcs] == [dm.dem_dtc_of_event(0)]
            c.clear_dtc(0xFFFFFF)  # through the 0x78 until the image is written
            assert c.get_number_of_dtc_by_status_mask(dm.DEM_UDS_STATUS_CDTC).service_data.dtc_count == 0
    finally:
        stop.set()
        t.join()
        bus.shutdown()
