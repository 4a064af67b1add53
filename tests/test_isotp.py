"""The ISO-TP endpoint (``firmware_py/isotp.py``) rule by rule: each frame type, the escapes,
padding, flow control (CTS, WAIT, OVFLW, block size, STmin), each abort and each timeout."""

from __future__ import annotations

import pytest

from firmware_py import isotp as tp

RX_OK, RX_ERR, TX_OK, TX_ERR = (
    tp.ISOTP_IND_RX_OK,
    tp.ISOTP_IND_RX_ERR,
    tp.ISOTP_IND_TX_OK,
    tp.ISOTP_IND_TX_ERR,
)
PAD = 0x55


def endpoint(**fields) -> tp.Isotp:
    ep = tp.Isotp()
    assert tp.isotp_reset(ep, tp.IsotpConfig(padding=PAD, **fields)) == tp.ISOTP_OK
    return ep


def take(ep: tp.Isotp) -> tuple[int, bytes]:
    """The next frame (``b""`` for none) and the indications."""
    out = bytearray(tp.ISOTP_CAN_DL_MAX)
    ind, n = tp.isotp_tx_frame(ep, out)
    assert out[n:] == bytes(tp.ISOTP_CAN_DL_MAX - n)
    return ind, bytes(out[:n])


def ticks(ep: tp.Isotp, n: int) -> list[int]:
    return [tp.isotp_tick(ep) for _ in range(n)]


def message(n: int) -> bytes:
    return bytes((7 * i + 3) & 0xFF for i in range(n))


def padded(frame: bytes, length: int) -> bytes:
    return frame + bytes([PAD]) * (length - len(frame))


# --- configuration ------------------------------------------------------------------------------


def test_the_defaults_are_iso_15765_2s_and_the_buffer_needs_no_escape():
    cfg = tp.IsotpConfig()
    assert (cfg.n_as_ms, cfg.n_ar_ms, cfg.n_bs_ms, cfg.n_cr_ms) == (1000, 1000, 1000, 1000)
    assert cfg.tx_dl == 64 and tp.isotp_config_ok(cfg)
    assert tp.ISOTP_BUF_SIZE <= tp.ISOTP_FF_DL_12BIT_MAX  # every 32-bit FF_DL is above the buffer


@pytest.mark.parametrize(
    "fields",
    [
        {"tx_dl": 7},
        {"tx_dl": 9},
        {"tx_dl": 65},
        {"st_min": 0x80},
        {"st_min": 0xF0},
        {"st_min": 0xFA},
        {"n_as_ms": 0},
        {"n_ar_ms": 0},
        {"n_bs_ms": 0},
        {"n_cr_ms": 0},
        {"n_bs_ms": 65536},  # what the C types cannot hold
        {"padding": 256},
        {"block_size": -1},
        {"st_min": -1},
    ],
)
def test_a_refused_config_leaves_the_endpoint_unconfigured(fields):
    ep = tp.Isotp()
    assert tp.isotp_reset(ep, tp.IsotpConfig(**fields)) == tp.ISOTP_E_CONFIG
    assert all(getattr(ep.cfg, name) == 0 for name in tp.IsotpConfig.C_TYPES)
    assert tp.isotp_send(ep, b"\x01", 1) == tp.ISOTP_E_CONFIG
    assert tp.isotp_rx_frame(ep, b"\x01\x3e") == 0 and ep.rx_len == 0


def test_send_refuses_empty_too_long_and_busy():
    ep = endpoint()
    assert tp.isotp_send(ep, b"", 0) == tp.ISOTP_E_LENGTH
    assert tp.isotp_send(ep, bytes(4096), 4096) == tp.ISOTP_E_LENGTH
    assert ep.tx_state == tp.ISOTP_TX_IDLE
    assert tp.isotp_send(ep, b"\x01", 1) == tp.ISOTP_OK
    assert tp.isotp_send(ep, b"\x02", 1) == tp.ISOTP_E_BUSY
    assert take(ep) == (TX_OK, padded(b"\x01\x01", 8))


def test_helpers():
    assert [tp.isotp_padded_length(n) for n in (1, 8, 9, 12, 13, 24, 25, 33, 48, 49, 64)] == [
        8, 8, 12, 12, 16, 24, 32, 48, 48, 64, 64,
    ]  # fmt: skip
    assert [n for n in range(70) if tp.isotp_can_dl_ok(n)] == [*range(9), 12, 16, 20, 24, 32, 48, 64]
    assert [tp.isotp_stmin_ticks(s) for s in (0, 1, 0x7F, 0x80, 0xF0, 0xF1, 0xF9, 0xFA, 0xFF)] == [
        0, 1, 127, 127, 127, 1, 1, 127, 127,
    ]  # fmt: skip


# --- single frames ----------------------------------------------------------------------------


def test_classic_single_frames_received_padded_or_not():
    ep = endpoint()
    assert tp.isotp_rx_frame(ep, b"\x03\x22\xf1\x90") == RX_OK
    assert bytes(ep.rx_buf[: ep.rx_len]) == b"\x22\xf1\x90"
    assert tp.isotp_rx_frame(ep, padded(b"\x07" + message(7), 8)) == RX_OK and ep.rx_len == 7
    assert bytes(ep.rx_buf[:7]) == message(7)
    for frame in (b"\x00\x01\x02", b"\x04\x01\x02\x03", padded(b"\x08" + message(7), 8)):
        assert tp.isotp_rx_frame(ep, frame) == 0  # SF_DL 0, beyond the frame, 8 in 8 bytes
    assert ep.rx_len == 7


def test_escape_single_frames_received():
    ep = endpoint()
    assert tp.isotp_rx_frame(ep, padded(b"\x00\x0a" + message(10), 12)) == RX_OK
    assert ep.rx_len == 10 and bytes(ep.rx_buf[:10]) == message(10)
    assert tp.isotp_rx_frame(ep, b"\x00\x3e" + message(62)) == RX_OK and ep.rx_len == 62
    for frame in (
        b"\x00\x3f" + message(62),  # SF_DL 63 in 64 bytes
        b"\x00\x00" + message(62),  # SF_DL 0
        padded(b"\x01\x0a" + message(10), 12),  # the nibble not 0 with CAN_DL > 8
        padded(b"\x00\x05" + message(5), 8),  # the escape in a classic frame
    ):
        assert tp.isotp_rx_frame(ep, frame) == 0
    assert ep.rx_len == 62


@pytest.mark.parametrize("length", [0, 9, 10, 13, 63, 65])
def test_a_frame_of_no_can_fd_length_is_ignored(length):
    ep = endpoint()
    frame = bytes([min(length - 2, 7) if 0 < length <= 8 else 0, max(length - 2, 0)]) + bytes(
        max(length - 2, 0)
    )
    assert tp.isotp_rx_frame(ep, frame[:length]) == 0 and ep.rx_len == 0


def test_an_unknown_pci_is_ignored():
    ep = endpoint()
    for first in (0x40, 0x7F, 0xF0):
        assert tp.isotp_rx_frame(ep, bytes([first]) + bytes(7)) == 0
    assert ep.rx_state == tp.ISOTP_RX_IDLE and ep.rx_len == 0


@pytest.mark.parametrize(
    ("n", "frame"),
    [
        (1, padded(b"\x01\x03", 8)),
        (7, padded(b"\x07" + message(7), 8)),
        (8, padded(b"\x00\x08" + message(8), 12)),  # the escape from 8 bytes on
        (11, padded(b"\x00\x0b" + message(11), 16)),
        (62, b"\x00\x3e" + message(62)),
    ],
)
def test_single_frames_sent_padded_to_the_next_can_fd_length(n, frame):
    ep = endpoint()
    assert tp.isotp_send(ep, message(n), n) == tp.ISOTP_OK
    assert take(ep) == (TX_OK, frame)
    assert take(ep) == (0, b"") and ep.tx_state == tp.ISOTP_TX_IDLE


def test_a_classic_tx_dl_sends_8_bytes_as_a_first_frame():
    ep = endpoint(tx_dl=8)
    assert tp.isotp_send(ep, message(8), 8) == tp.ISOTP_OK
    assert take(ep) == (0, b"\x10\x08" + message(6))
    assert tp.isotp_rx_frame(ep, padded(b"\x30\x00\x00", 8)) == 0
    assert take(ep) == (TX_OK, padded(b"\x21" + message(8)[6:], 8))


# --- multi-frame transmission -------------------------------------------------------------------


def test_first_and_consecutive_frames_sent_with_sn_wrapping():
    ep = endpoint(tx_dl=8)
    data = message(200)
    assert tp.isotp_send(ep, data, 200) == tp.ISOTP_OK
    ind, ff = take(ep)
    assert ff == b"\x10\xc8" + data[:6] and ind == 0
    assert take(ep) == (0, b"") and ep.tx_state == tp.ISOTP_TX_WAIT_FC  # nothing before the FC
    assert tp.isotp_rx_frame(ep, b"\x30\x00\x00") == 0
    frames = []
    while True:
        ind, frame = take(ep)
        if not frame:
            break
        frames.append((ind, frame))
    assert [f[0] for _i, f in frames] == [0x20 | (k & 0x0F) for k in range(1, 29)]  # 1..15, 0, 1 ..
    assert b"".join(f[1:] for _i, f in frames)[: 200 - 6] == data[6:]
    assert frames[-1] == (TX_OK, padded(b"\x2c" + data[195:], 8))
    assert [i for i, _f in frames[:-1]] == [0] * 27


def test_fd_first_frame_and_a_last_cf_padded_to_the_next_length():
    ep = endpoint()
    data = message(100)
    assert tp.isotp_send(ep, data, 100) == tp.ISOTP_OK
    assert take(ep) == (0, b"\x10\x64" + data[:62])
    assert tp.isotp_rx_frame(ep, padded(b"\x30\x00\x00", 8)) == 0
    assert take(ep) == (TX_OK, padded(b"\x21" + data[62:], 48))  # 39 bytes: CAN_DL 48


def test_block_size_and_stmin_of_the_receivers_flow_control():
    ep = endpoint(tx_dl=8)
    assert tp.isotp_send(ep, message(40), 40) == tp.ISOTP_OK  # FF 6 bytes, 5 CFs
    take(ep)
    assert tp.isotp_rx_frame(ep, b"\x30\x02\x03") == 0  # BS 2, STmin 3 ms
    assert take(ep)[1][0] == 0x21
    assert take(ep) == (0, b"") and ticks(ep, 2) == [0, 0] and take(ep) == (0, b"")
    assert ticks(ep, 1) == [0] and take(ep)[1][0] == 0x22  # 3 ticks after the first
    assert ep.tx_state == tp.ISOTP_TX_WAIT_FC  # the block is full
    ticks(ep, 10)
    assert take(ep) == (0, b"")
    assert tp.isotp_rx_frame(ep, b"\x30\x00\xf5") == 0  # BS 0, 500 us: one tick
    assert take(ep)[1][0] == 0x23  # the first CF after a flow control at once
    assert take(ep) == (0, b"") and ticks(ep, 1) == [0] and take(ep)[1][0] == 0x24
    ticks(ep, 1)
    assert take(ep) == (TX_OK, padded(b"\x25" + message(40)[34:], 8))


@pytest.mark.parametrize("st_min", [0x80, 0xF0, 0xFA, 0xFF])
def test_a_reserved_stmin_is_127_ms(st_min):
    ep = endpoint(tx_dl=8)
    assert tp.isotp_send(ep, message(20), 20) == tp.ISOTP_OK
    take(ep)
    tp.isotp_rx_frame(ep, bytes([0x30, 0, st_min]))
    take(ep)
    assert ticks(ep, 126) == [0] * 126 and take(ep) == (0, b"")
    ticks(ep, 1)
    assert take(ep)[1][0] == 0x22


def test_wait_restarts_n_bs_and_the_timeout_is_n_bs():
    ep = endpoint(n_bs_ms=50)
    assert tp.isotp_send(ep, message(100), 100) == tp.ISOTP_OK
    take(ep)
    assert ticks(ep, 49) == [0] * 49
    assert tp.isotp_rx_frame(ep, b"\x31\x00\x00") == 0  # WAIT
    assert ticks(ep, 49) == [0] * 49
    assert ticks(ep, 1) == [TX_ERR] and ep.tx_result == tp.N_TIMEOUT_BS
    assert ep.tx_state == tp.ISOTP_TX_IDLE and take(ep) == (0, b"")


@pytest.mark.parametrize(
    ("fs", "result"), [(2, tp.N_BUFFER_OVFLW), (3, tp.N_INVALID_FS), (15, tp.N_INVALID_FS)]
)
def test_an_overflow_or_unknown_flow_status_aborts(fs, result):
    ep = endpoint()
    tp.isotp_send(ep, message(100), 100)
    take(ep)
    assert tp.isotp_rx_frame(ep, padded(bytes([0x30 | fs, 0, 0]), 8)) == TX_ERR
    assert ep.tx_result == result and ep.tx_state == tp.ISOTP_TX_IDLE


def test_a_flow_control_not_awaited_or_short_is_ignored():
    ep = endpoint()
    assert tp.isotp_rx_frame(ep, padded(b"\x32\x00\x00", 8)) == 0  # idle
    tp.isotp_send(ep, message(100), 100)
    assert tp.isotp_rx_frame(ep, padded(b"\x30\x00\x00", 8)) == 0  # before the FF left
    assert ep.tx_state == tp.ISOTP_TX_FIRST
    take(ep)
    assert tp.isotp_rx_frame(ep, b"\x32\x00") == 0 and ep.tx_state == tp.ISOTP_TX_WAIT_FC


def test_n_as_a_frame_not_taken():
    ep = endpoint(n_as_ms=20)
    tp.isotp_send(ep, b"\x01", 1)
    assert ticks(ep, 19) == [0] * 19 and ticks(ep, 1) == [TX_ERR]
    assert ep.tx_result == tp.N_TIMEOUT_A and take(ep) == (0, b"")
    tp.isotp_send(ep, message(100), 100)  # and a CF not taken
    take(ep)
    tp.isotp_rx_frame(ep, b"\x30\x00\x00")
    assert ticks(ep, 19) == [0] * 19 and ticks(ep, 1) == [TX_ERR] and ep.tx_result == tp.N_TIMEOUT_A


# --- multi-frame reception ----------------------------------------------------------------------


def receive_first(ep, data: bytes, can_dl: int = 64) -> int:
    n = len(data)
    return tp.isotp_rx_frame(ep, bytes([0x10 | (n >> 8), n & 0xFF]) + data[: can_dl - 2])


def test_a_first_frame_asks_for_the_configs_flow_control_then_the_cfs_complete_it():
    ep = endpoint(block_size=2, st_min=0xF3)
    data = message(300)
    assert receive_first(ep, data) == 0
    assert take(ep) == (0, padded(b"\x30\x02\xf3", 8))
    pos, sn, fcs = 62, 1, 1
    while pos < 300:
        chunk = data[pos : pos + 63]
        frame = bytes([0x20 | sn]) + chunk
        ind = tp.isotp_rx_frame(
            ep, frame if len(chunk) == 63 else padded(frame, 8 if len(frame) <= 8 else 64)
        )
        pos, sn = pos + len(chunk), (sn + 1) & 0x0F
        if pos < 300 and sn % 2 == 1:  # after every 2 CFs a flow control
            assert ind == 0 and take(ep) == (0, padded(b"\x30\x02\xf3", 8))
            fcs += 1
    assert ind == RX_OK and bytes(ep.rx_buf[:300]) == data and ep.rx_len == 300
    assert fcs == 2  # 4 CFs of 63 bytes, the last of 49 (62 + 4 * 63 >= 300)
    assert ep.rx_state == tp.ISOTP_RX_IDLE


def test_cf_lengths():
    ep = endpoint()
    data = message(100)
    receive_first(ep, data)
    take(ep)
    assert tp.isotp_rx_frame(ep, b"\x21" + data[62:73]) == 0  # 12 bytes, neither 64 nor the last
    assert ep.rx_pos == 62
    assert tp.isotp_rx_frame(ep, padded(b"\x21" + data[62:], 48)) == RX_OK  # the last, 48 < RX_DL
    assert bytes(ep.rx_buf[:100]) == data
    receive_first(ep, data)
    take(ep)
    assert tp.isotp_rx_frame(ep, b"\x21" + data[62:86]) == 0  # 25 bytes: no CAN FD length
    assert tp.isotp_rx_frame(ep, padded(b"\x21" + data[62:80], 20)) == 0  # too short for the rest
    assert ep.rx_pos == 62 and ep.rx_state == tp.ISOTP_RX_CF


def test_a_wrong_sn_aborts():
    ep = endpoint()
    data = message(200)
    receive_first(ep, data)
    take(ep)
    assert tp.isotp_rx_frame(ep, b"\x21" + data[62:125]) == 0
    assert tp.isotp_rx_frame(ep, b"\x23" + data[125:188]) == RX_ERR
    assert ep.rx_result == tp.N_WRONG_SN and ep.rx_state == tp.ISOTP_RX_IDLE
    assert tp.isotp_rx_frame(ep, padded(b"\x24" + data[188:], 16)) == 0  # a CF when idle: ignored


def test_a_cf_before_the_flow_control_left_is_ignored():
    ep = endpoint()
    data = message(100)
    receive_first(ep, data)
    assert tp.isotp_rx_frame(ep, padded(b"\x21" + data[62:], 48)) == 0 and ep.rx_pos == 62


def test_first_frame_checks():
    ep = endpoint()
    assert tp.isotp_rx_frame(ep, b"\x10\x3e" + message(62)) == 0  # FF_DL 62: an SF carries it
    assert tp.isotp_rx_frame(ep, b"\x10\x07" + message(6)) == 0  # 7 in a classic FF
    assert tp.isotp_rx_frame(ep, b"\x10\x14" + message(5)) == 0  # 7 bytes: too short
    assert tp.isotp_rx_frame(ep, b"\x10\x00\x00\x00\x0f\xff" + message(58)) == 0  # escape of 4095
    assert ep.rx_state == tp.ISOTP_RX_IDLE
    assert tp.isotp_rx_frame(ep, b"\x10\x08" + message(6)) == 0 and ep.rx_state == tp.ISOTP_RX_FC


@pytest.mark.parametrize("ff_dl", [4096, 1 << 20, 0xFFFFFFFF])
def test_an_escape_first_frame_above_the_buffer_gets_an_overflow(ff_dl):
    ep = endpoint(block_size=4, st_min=2)
    frame = b"\x10\x00" + ff_dl.to_bytes(4, "big") + message(58)
    assert tp.isotp_rx_frame(ep, frame) == RX_ERR and ep.rx_result == tp.N_BUFFER_OVFLW
    assert take(ep) == (0, padded(b"\x32\x04\x02", 8))
    assert ep.rx_state == tp.ISOTP_RX_IDLE


def test_a_new_sf_or_ff_interrupts_a_reception():
    ep = endpoint()
    receive_first(ep, message(100))
    take(ep)
    assert tp.isotp_rx_frame(ep, b"\x02\x3e\x00") == RX_ERR | RX_OK
    assert ep.rx_result == tp.N_UNEXP_PDU and bytes(ep.rx_buf[:2]) == b"\x3e\x00" and ep.rx_len == 2
    receive_first(ep, message(100))
    assert receive_first(ep, message(300)) == RX_ERR and ep.rx_result == tp.N_UNEXP_PDU
    assert ep.rx_len == 300 and ep.rx_state == tp.ISOTP_RX_FC


def test_n_ar_the_flow_control_not_taken_and_n_cr():
    ep = endpoint(n_ar_ms=30, n_cr_ms=40)
    data = message(200)
    receive_first(ep, data)
    assert ticks(ep, 29) == [0] * 29 and ticks(ep, 1) == [RX_ERR] and ep.rx_result == tp.N_TIMEOUT_A
    assert take(ep) == (0, b"")
    receive_first(ep, data)
    take(ep)
    assert ticks(ep, 39) == [0] * 39
    assert tp.isotp_rx_frame(ep, b"\x21" + data[62:125]) == 0  # a CF restarts N_Cr
    assert ticks(ep, 39) == [0] * 39 and ticks(ep, 1) == [RX_ERR] and ep.rx_result == tp.N_TIMEOUT_CR


def test_the_flow_control_goes_before_the_transmit_channels_frame():
    ep = endpoint()
    tp.isotp_send(ep, b"\x7f\x22\x78", 3)
    receive_first(ep, message(100))
    assert take(ep)[1][0] == 0x30
    assert take(ep) == (TX_OK, padded(b"\x03\x7f\x22\x78", 8))


def test_reset_clears_both_channels():
    ep = endpoint()
    receive_first(ep, message(100))
    tp.isotp_send(ep, message(100), 100)
    assert tp.isotp_reset(ep, tp.IsotpConfig(tx_dl=8)) == tp.ISOTP_OK
    assert ep.rx_state == ep.tx_state == 0 and ep.cfg.tx_dl == 8
    assert bytes(ep.rx_buf) == bytes(ep.tx_buf) == bytes(tp.ISOTP_BUF_SIZE)


@pytest.mark.parametrize(
    "frame",
    [
        bytes([0x00]) + b"\xcc" * 7,  # SF_DL 0
        bytes([0x08]) + b"\xcc" * 7,  # SF_DL 8 in an 8-byte frame: one byte more than it holds
        bytes([0x00, 0x00]) + b"\xcc" * 10,  # the CAN FD escape with SF_DL 0
        bytes([0x00, 0x0B]) + b"\xcc" * 10,  # escape, SF_DL 11 in 12 bytes: one more than it holds
        bytes([0x01, 0x05]) + b"\xcc" * 10,  # the escape's low nibble not 0
    ],
)
def test_a_single_frame_of_an_impossible_length_is_ignored(frame):
    ep = tp.Isotp()
    assert tp.isotp_reset(ep, tp.IsotpConfig()) == tp.ISOTP_OK
    assert tp.isotp_rx_frame(ep, frame) == 0 and ep.rx_len == 0
    assert tp.isotp_sf_dl(frame, len(frame))[0] == 0
