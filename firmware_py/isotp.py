"""ISO-TP (ISO 15765-2:2016) on CAN FD: one endpoint, one receive and one transmit channel.

The transport layer under the UDS server (issue 21); normal addressing (the whole frame is
the N_PDU, the 11-bit identifiers are the caller's: it hands :func:`isotp_rx_frame` the
frames of the request identifier and sends what :func:`isotp_tx_frame` returns on the
response identifier). Not yet called by ``ecu_step``. The parameters and the choices are
``docs/diagnostics.md``.

The caller runs, once per 1 ms task run: :func:`isotp_tick` once, :func:`isotp_rx_frame` for
every frame received since the last run, the upper layer (which may call :func:`isotp_send`),
then :func:`isotp_tx_frame` until it returns no frame (or as many as its transmit mailboxes
take). Each of the four returns the indications it raised (``ISOTP_IND_*`` bits, also kept in
``ind``):

* ``ISOTP_IND_RX_OK``: a message is complete in ``rx_buf[:rx_len]``; it stays there until
  the next single or first frame starts a reception (the upper layer reads it in the task
  run it is indicated in);
* ``ISOTP_IND_RX_ERR``: a reception ended without a message, ``rx_result`` says why;
* ``ISOTP_IND_TX_OK``: the last frame of the message was handed out;
* ``ISOTP_IND_TX_ERR``: the transmission was aborted, ``tx_result`` says why.

A frame with an invalid CAN FD length (not 1..8, 12, 16, 20, 24, 32, 48, 64), an unknown
PCI type, or not valid in the channel's state is ignored: no indication.

Receive channel:

* single frame: ``CAN_DL <= 8``: ``SF_DL`` in the low nibble of byte 0, 1..``CAN_DL - 1``;
  ``CAN_DL > 8``: byte 0 is 0x00 (the escape) and byte 1 is ``SF_DL``, 1..``CAN_DL - 2``.
  Any other SF is ignored.
* first frame: ``CAN_DL`` (>= 8, a CAN FD length) is the sender's ``TX_DL`` and becomes
  ``RX_DL``; ``FF_DL`` is 12 bits, or with bits 0..11 zero the 32 bits of bytes 2..5 (the
  escape, valid only above 4095). An FF_DL a single frame of ``RX_DL`` would carry is
  ignored. Above ``ISOTP_BUF_SIZE`` the FF is refused with a flow control OVFLW (and
  ``ISOTP_IND_RX_ERR`` with ``N_BUFFER_OVFLW``), else a flow control CTS with the config's
  ``block_size`` and ``st_min`` is due at once.
* consecutive frames: SN 1, 2, ..15, 0, 1 ... ; a wrong SN aborts with ``N_WRONG_SN``. A CF
  is ``RX_DL`` long, or shorter (down to the remaining bytes plus its PCI byte) when it is
  the last; any other length is ignored. After ``block_size`` CFs (0: no limit) the next
  flow control CTS is due.
* an SF or FF while a reception is in progress (or its flow control is due) ends it with
  ``N_UNEXP_PDU`` and is then processed as the start of a new one.
* timeouts: ``N_Ar`` from the flow control due to the caller taking it (``N_TIMEOUT_A``),
  ``N_Cr`` from the flow control taken, or a CF received, to the next CF (``N_TIMEOUT_CR``).

Transmit channel (:func:`isotp_send`, 1..``ISOTP_BUF_SIZE`` bytes, copied; refused while a
transmission is in progress):

* up to 7 bytes a single frame with ``SF_DL`` in the nibble; up to ``TX_DL - 2`` (62) the
  escape single frame; longer a first frame of ``TX_DL`` bytes with the 12-bit ``FF_DL`` (the
  buffer never needs the 32-bit escape), then CFs of ``TX_DL`` bytes, the last one shorter;
* padding: every frame shorter than 8 bytes is padded to 8, every longer one to the next CAN
  FD length, with the config's ``padding`` byte (flow controls too);
* flow control: CTS gives the block size (0: no limit) and STmin, WAIT restarts ``N_Bs``,
  OVFLW aborts with ``N_BUFFER_OVFLW``, any other flow status with ``N_INVALID_FS``; a flow
  control when none is awaited is ignored;
* STmin 0x00..0x7F is 0..127 ms, 0xF1..0xF9 (100..900 us) one tick, the reserved values
  127 ms (the longest, as ISO 15765-2 says); the next CF is due that many ticks after the
  previous was taken (STmin 0: at once, so a whole block may leave in one task run);
* timeouts: ``N_As`` from a frame being due to the caller taking it (``N_TIMEOUT_A``), ``N_Bs``
  from the FF or a block's last CF taken (or a WAIT received) to the next flow control
  (``N_TIMEOUT_BS``). ``N_Br`` and ``N_Cs`` are performance requirements of ISO 15765-2 and
  no timeouts: the flow control is due in the task run of the frame that asks for it, and a
  CF in the tick its STmin ends.

A frame is transmitted (``N_As``, ``N_Ar`` met) when :func:`isotp_tx_frame` returns it: a
polled endpoint has no confirmation from the controller. When a flow control and a frame of
the transmit channel are both due, the flow control goes first. Timers count
:func:`isotp_tick` calls: a timer of ``n`` started in a task run expires at the tick of the
``n``-th run after it (with the tick first in the run, ``n`` ms after the run that started it,
so at least ``n`` ms after the frame that started it arrived, and less than ``n + 1``).

Scaling and overflow: lengths and positions ``uint16_t`` <= ``ISOTP_BUF_SIZE`` (4095), the
32-bit escape FF_DL is only compared with 4095 (bytes 2..5 read one at a time); timers
``uint16_t`` counted down from the config's 1..65535; STmin ticks and the SN ``uint8_t``. No
multiplication or division.
"""

from __future__ import annotations

#: Bytes of the receive and of the transmit buffer: the largest FF_DL without the 32-bit escape.
ISOTP_BUF_SIZE = 4095
ISOTP_CAN_DL_MAX = 64  # the largest CAN FD frame
ISOTP_FF_DL_12BIT_MAX = 4095  # the largest 12-bit FF_DL

# PCI types (high nibble of byte 0)
ISOTP_PCI_SF = 0
ISOTP_PCI_FF = 1
ISOTP_PCI_CF = 2
ISOTP_PCI_FC = 3
# Flow status of a flow control
ISOTP_FS_CTS = 0
ISOTP_FS_WAIT = 1
ISOTP_FS_OVFLW = 2
#: STmin used for a reserved STmin value (ISO 15765-2: the longest, 127 ms).
ISOTP_STMIN_RESERVED_MS = 0x7F

# N_Result of an ended reception or transmission (ISO 15765-2's names; the values are ours)
N_OK = 0
N_TIMEOUT_A = 1
N_TIMEOUT_BS = 2
N_TIMEOUT_CR = 3
N_WRONG_SN = 4
N_INVALID_FS = 5
N_UNEXP_PDU = 6
N_BUFFER_OVFLW = 7

# Indications (bits of what each function returns)
ISOTP_IND_RX_OK = 0x01
ISOTP_IND_RX_ERR = 0x02
ISOTP_IND_TX_OK = 0x04
ISOTP_IND_TX_ERR = 0x08

# Return codes of isotp_reset and isotp_send
ISOTP_OK = 0
ISOTP_E_CONFIG = 1  # the config is refused (isotp_config_ok), or the endpoint has none
ISOTP_E_BUSY = 2  # a transmission is in progress
ISOTP_E_LENGTH = 3  # 0 bytes, or more than ISOTP_BUF_SIZE
ISOTP_E_NULL = 4  # the C twin's NULL pointer (the Python raises instead)

# Receive channel states
ISOTP_RX_IDLE = 0
ISOTP_RX_FC = 1  # a flow control (rx_fs) is due
ISOTP_RX_CF = 2  # waiting for a consecutive frame
# Transmit channel states
ISOTP_TX_IDLE = 0
ISOTP_TX_FIRST = 1  # the single or first frame is due
ISOTP_TX_WAIT_FC = 2  # waiting for a flow control
ISOTP_TX_GAP = 3  # STmin runs before the next CF
ISOTP_TX_CF = 4  # a consecutive frame is due


class IsotpConfig:
    """The endpoint's parameters (``isotp_config_t``); the defaults are ISO 15765-2's."""

    C_TYPE_NAME = "isotp_config_t"
    C_TYPES = {
        "tx_dl": "uint8_t",  # TX_DL: 8, 12, 16, 20, 24, 32, 48 or 64
        "padding": "uint8_t",  # the padding byte
        "block_size": "uint8_t",  # BS of the flow controls sent (0: no limit)
        "st_min": "uint8_t",  # STmin of the flow controls sent (0x00..0x7F, 0xF1..0xF9)
        "n_as_ms": "uint16_t",  # N_As, 1..65535 ticks
        "n_ar_ms": "uint16_t",  # N_Ar
        "n_bs_ms": "uint16_t",  # N_Bs
        "n_cr_ms": "uint16_t",  # N_Cr
    }
    __slots__ = tuple(C_TYPES)

    def __init__(
        self,
        tx_dl: int = 64,
        padding: int = 0xCC,
        block_size: int = 0,
        st_min: int = 0,
        n_as_ms: int = 1000,
        n_ar_ms: int = 1000,
        n_bs_ms: int = 1000,
        n_cr_ms: int = 1000,
    ) -> None:
        self.tx_dl = tx_dl
        self.padding = padding
        self.block_size = block_size
        self.st_min = st_min
        self.n_as_ms = n_as_ms
        self.n_ar_ms = n_ar_ms
        self.n_bs_ms = n_bs_ms
        self.n_cr_ms = n_cr_ms


class Isotp:
    """One endpoint's state (``isotp_t``)."""

    C_TYPE_NAME = "isotp_t"
    C_TYPES = {
        "cfg": "isotp_config_t",  # copied by isotp_reset
        "rx_state": "uint8_t",  # ISOTP_RX_*
        "rx_fs": "uint8_t",  # flow status of the due flow control
        "rx_dl": "uint8_t",  # RX_DL: the first frame's CAN_DL
        "rx_sn": "uint8_t",  # SN of the next CF
        "rx_bs_left": "uint8_t",  # CFs until the next flow control (0: no limit)
        "rx_result": "uint8_t",  # N_* of the last ISOTP_IND_RX_ERR
        "tx_state": "uint8_t",  # ISOTP_TX_*
        "tx_sn": "uint8_t",  # SN of the next CF
        "tx_bs": "uint8_t",  # block size of the last CTS
        "tx_bs_left": "uint8_t",  # CFs until the next flow control (with tx_bs > 0)
        "tx_stmin": "uint8_t",  # STmin of the last CTS, ticks
        "tx_gap": "uint8_t",  # ticks until the next CF is due
        "tx_result": "uint8_t",  # N_* of the last ISOTP_IND_TX_ERR
        "ind": "uint8_t",  # ISOTP_IND_* of the last call
        "rx_timer": "uint16_t",  # ticks left of N_Ar or N_Cr
        "rx_len": "uint16_t",  # FF_DL (or SF_DL) of the message
        "rx_pos": "uint16_t",  # bytes received
        "tx_timer": "uint16_t",  # ticks left of N_As or N_Bs
        "tx_len": "uint16_t",  # bytes to send
        "tx_pos": "uint16_t",  # bytes sent
        "rx_buf": f"uint8_t[{ISOTP_BUF_SIZE}]",
        "tx_buf": f"uint8_t[{ISOTP_BUF_SIZE}]",
    }
    __slots__ = tuple(C_TYPES)

    def __init__(self) -> None:
        self.cfg = IsotpConfig(0, 0, 0, 0, 0, 0, 0, 0)  # not configured, as a zeroed isotp_t
        self.rx_buf = bytearray(ISOTP_BUF_SIZE)
        self.tx_buf = bytearray(ISOTP_BUF_SIZE)
        _clear(self)


def isotp_can_dl_ok(length: int) -> bool:
    """A CAN FD frame's data length: 0..8, 12, 16, 20, 24, 32, 48, 64."""
    if length <= 8:
        return length >= 0
    return length in (12, 16, 20, 24, 32, 48, 64)


def isotp_padded_length(length: int) -> int:
    """The CAN_DL a frame of ``length`` bytes (1..64) is padded to: 8, or the next CAN FD length."""
    if length <= 8:
        return 8
    if length <= 12:
        return 12
    if length <= 16:
        return 16
    if length <= 20:
        return 20
    if length <= 24:
        return 24
    if length <= 32:
        return 32
    if length <= 48:
        return 48
    return 64


def isotp_stmin_ticks(st_min: int) -> int:
    """The ticks a received STmin byte asks for (module docstring)."""
    if st_min <= 0x7F:
        return st_min
    if 0xF1 <= st_min <= 0xF9:
        return 1
    return ISOTP_STMIN_RESERVED_MS


def isotp_config_ok(cfg: IsotpConfig) -> bool:
    """TX_DL >= 8 a CAN FD length, STmin not reserved, every timeout 1..65535 ticks (and, as the
    C types hold, the padding and the block size 0..255)."""
    if cfg.tx_dl < 8 or not isotp_can_dl_ok(cfg.tx_dl):
        return False
    if not (0 <= cfg.padding <= 0xFF and 0 <= cfg.block_size <= 0xFF and cfg.st_min >= 0):
        return False
    if cfg.n_as_ms > 0xFFFF or cfg.n_ar_ms > 0xFFFF or cfg.n_bs_ms > 0xFFFF or cfg.n_cr_ms > 0xFFFF:
        return False
    if cfg.st_min > 0x7F and not (0xF1 <= cfg.st_min <= 0xF9):
        return False
    return cfg.n_as_ms > 0 and cfg.n_ar_ms > 0 and cfg.n_bs_ms > 0 and cfg.n_cr_ms > 0


def _clear(ep: Isotp) -> None:
    ep.rx_state = ISOTP_RX_IDLE
    ep.rx_fs = ISOTP_FS_CTS
    ep.rx_dl = 0
    ep.rx_sn = 0
    ep.rx_bs_left = 0
    ep.rx_result = N_OK
    ep.tx_state = ISOTP_TX_IDLE
    ep.tx_sn = 0
    ep.tx_bs = 0
    ep.tx_bs_left = 0
    ep.tx_stmin = 0
    ep.tx_gap = 0
    ep.tx_result = N_OK
    ep.ind = 0
    ep.rx_timer = 0
    ep.rx_len = 0
    ep.rx_pos = 0
    ep.tx_timer = 0
    ep.tx_len = 0
    ep.tx_pos = 0
    i = 0
    while i < ISOTP_BUF_SIZE:
        ep.rx_buf[i] = 0
        ep.tx_buf[i] = 0
        i += 1


def isotp_reset(ep: Isotp, cfg: IsotpConfig) -> int:
    """Both channels idle, buffers zeroed, ``cfg`` copied. ``ISOTP_E_CONFIG`` when
    :func:`isotp_config_ok` refuses it: the endpoint is cleared and not configured (its config
    all 0, as a zeroed ``isotp_t``), it ignores every frame and refuses every send."""
    _clear(ep)
    ok = isotp_config_ok(cfg)
    for name in IsotpConfig.C_TYPES:
        setattr(ep.cfg, name, getattr(cfg, name) if ok else 0)
    return ISOTP_OK if ok else ISOTP_E_CONFIG


def _rx_abort(ep: Isotp, result: int) -> int:
    ep.rx_state = ISOTP_RX_IDLE
    ep.rx_timer = 0
    ep.rx_result = result
    return ISOTP_IND_RX_ERR


def _tx_abort(ep: Isotp, result: int) -> int:
    ep.tx_state = ISOTP_TX_IDLE
    ep.tx_timer = 0
    ep.tx_gap = 0
    ep.tx_result = result
    return ISOTP_IND_TX_ERR


def _sf_max(length: int) -> int:
    """The most bytes a single frame of ``length`` (>= 8) carries: 7, or ``length - 2``."""
    if length <= 8:
        return 7
    return length - 2


def isotp_sf_dl(data, length: int) -> tuple[int, int]:
    """``(SF_DL, offset of the payload)`` of a single frame of ``length`` bytes (a CAN FD length)
    whose PCI type the caller checked: ``CAN_DL <= 8`` the low nibble of byte 0, 1..``CAN_DL - 1``;
    above, the escape (byte 0 is 0x00) and byte 1, 1..``CAN_DL - 2``. SF_DL 0: not a valid single
    frame. The receive channel's and the diagnostic task's functional requests' one rule.

    Scaling and overflow: comparisons only.
    """
    if length <= 8:
        sf_dl = data[0] & 0x0F
        if sf_dl == 0 or sf_dl > length - 1:
            return 0, 1
        return sf_dl, 1
    sf_dl = data[1]
    if (data[0] & 0x0F) != 0 or sf_dl == 0 or sf_dl > length - 2:
        return 0, 2
    return sf_dl, 2


def _rx_single(ep: Isotp, data, length: int) -> int:
    """A single frame; the caller checked the PCI type. Returns the indications."""
    sf_dl, offset = isotp_sf_dl(data, length)
    if sf_dl == 0:
        return 0
    ind = 0
    if ep.rx_state != ISOTP_RX_IDLE:
        ind = _rx_abort(ep, N_UNEXP_PDU)
    i = 0
    while i < sf_dl:
        ep.rx_buf[i] = data[offset + i]
        i += 1
    ep.rx_len = sf_dl
    ep.rx_pos = sf_dl
    return ind | ISOTP_IND_RX_OK


def _rx_first(ep: Isotp, data, length: int) -> int:
    """A first frame; the caller checked the PCI type. Returns the indications."""
    if length < 8:
        return 0
    ff_dl = ((data[0] & 0x0F) << 8) | data[1]
    offset = 2
    if ff_dl == 0:  # the 32-bit escape in bytes 2..5
        if data[2] == 0 and data[3] == 0 and ((data[4] << 8) | data[5]) <= ISOTP_FF_DL_12BIT_MAX:
            return 0  # an FF_DL that 12 bits carry: not valid
        offset = 6
        ff_dl = ISOTP_BUF_SIZE + 1  # above 4095, so above the buffer: only compared
    elif ff_dl <= _sf_max(length):
        return 0  # a single frame of RX_DL carries it: not valid
    ind = 0
    if ep.rx_state != ISOTP_RX_IDLE:
        ind = _rx_abort(ep, N_UNEXP_PDU)
    ep.rx_state = ISOTP_RX_FC
    ep.rx_timer = ep.cfg.n_ar_ms
    if ff_dl > ISOTP_BUF_SIZE:
        ep.rx_fs = ISOTP_FS_OVFLW
        ep.rx_result = N_BUFFER_OVFLW
        return ind | ISOTP_IND_RX_ERR
    ep.rx_fs = ISOTP_FS_CTS
    ep.rx_dl = length
    ep.rx_len = ff_dl
    n = length - offset
    i = 0
    while i < n:
        ep.rx_buf[i] = data[offset + i]
        i += 1
    ep.rx_pos = n
    ep.rx_sn = 1
    ep.rx_bs_left = ep.cfg.block_size
    return ind


def _rx_consecutive(ep: Isotp, data, length: int) -> int:
    """A consecutive frame; the caller checked the PCI type. Returns the indications."""
    if ep.rx_state != ISOTP_RX_CF:
        return 0  # not awaited (idle, or the flow control not yet taken)
    remaining = ep.rx_len - ep.rx_pos
    if length != ep.rx_dl and not (remaining <= length - 1 and length < ep.rx_dl):
        return 0  # neither RX_DL long nor a shorter last CF
    if (data[0] & 0x0F) != ep.rx_sn:
        return _rx_abort(ep, N_WRONG_SN)
    n = length - 1
    if n > remaining:
        n = remaining
    i = 0
    while i < n:
        ep.rx_buf[ep.rx_pos + i] = data[1 + i]
        i += 1
    ep.rx_pos += n
    ep.rx_sn = (ep.rx_sn + 1) & 0x0F
    if ep.rx_pos == ep.rx_len:
        ep.rx_state = ISOTP_RX_IDLE
        ep.rx_timer = 0
        return ISOTP_IND_RX_OK
    ep.rx_timer = ep.cfg.n_cr_ms
    if ep.cfg.block_size != 0:
        ep.rx_bs_left -= 1
        if ep.rx_bs_left == 0:
            ep.rx_state = ISOTP_RX_FC
            ep.rx_fs = ISOTP_FS_CTS
            ep.rx_timer = ep.cfg.n_ar_ms
            ep.rx_bs_left = ep.cfg.block_size
    return 0


def _rx_flow_control(ep: Isotp, data, length: int) -> int:
    """A flow control for the transmit channel. Returns the indications."""
    if ep.tx_state != ISOTP_TX_WAIT_FC or length < 3:
        return 0
    fs = data[0] & 0x0F
    if fs == ISOTP_FS_CTS:
        ep.tx_bs = data[1]
        ep.tx_bs_left = data[1]
        ep.tx_stmin = isotp_stmin_ticks(data[2])
        ep.tx_state = ISOTP_TX_CF  # the first CF of a block is due at once
        ep.tx_timer = ep.cfg.n_as_ms
        return 0
    if fs == ISOTP_FS_WAIT:
        ep.tx_timer = ep.cfg.n_bs_ms
        return 0
    if fs == ISOTP_FS_OVFLW:
        return _tx_abort(ep, N_BUFFER_OVFLW)
    return _tx_abort(ep, N_INVALID_FS)


def isotp_rx_frame(ep: Isotp, data) -> int:
    """One frame received on the request identifier (``data``, its length the CAN_DL)."""
    length = len(data)
    ind = 0
    if ep.cfg.tx_dl != 0 and length > 0 and length <= ISOTP_CAN_DL_MAX and isotp_can_dl_ok(length):
        pci = data[0] >> 4
        if pci == ISOTP_PCI_SF:
            ind = _rx_single(ep, data, length)
        elif pci == ISOTP_PCI_FF:
            ind = _rx_first(ep, data, length)
        elif pci == ISOTP_PCI_CF:
            ind = _rx_consecutive(ep, data, length)
        elif pci == ISOTP_PCI_FC:
            ind = _rx_flow_control(ep, data, length)
    ep.ind = ind
    return ind


def isotp_tick(ep: Isotp) -> int:
    """One 1 ms tick: the timeouts, and the STmin before the next CF."""
    ind = 0
    if ep.rx_state != ISOTP_RX_IDLE:
        ep.rx_timer -= 1
        if ep.rx_timer == 0:
            ind = _rx_abort(ep, N_TIMEOUT_A if ep.rx_state == ISOTP_RX_FC else N_TIMEOUT_CR)
    if ep.tx_state == ISOTP_TX_GAP:
        ep.tx_gap -= 1
        if ep.tx_gap == 0:
            ep.tx_state = ISOTP_TX_CF
            ep.tx_timer = ep.cfg.n_as_ms
    elif ep.tx_state != ISOTP_TX_IDLE:
        ep.tx_timer -= 1
        if ep.tx_timer == 0:
            ind |= _tx_abort(ep, N_TIMEOUT_BS if ep.tx_state == ISOTP_TX_WAIT_FC else N_TIMEOUT_A)
    ep.ind = ind
    return ind


def isotp_send(ep: Isotp, payload, length: int) -> int:
    """Start sending ``payload[:length]`` (copied); ``ISOTP_E_BUSY`` while a transmission is in
    progress, ``ISOTP_E_LENGTH`` for 0 or more than ``ISOTP_BUF_SIZE`` bytes, ``ISOTP_E_CONFIG``
    on an endpoint not configured (nothing changed)."""
    if ep.cfg.tx_dl == 0:
        return ISOTP_E_CONFIG
    if ep.tx_state != ISOTP_TX_IDLE:
        return ISOTP_E_BUSY
    if length == 0 or length > ISOTP_BUF_SIZE:
        return ISOTP_E_LENGTH
    i = 0
    while i < length:
        ep.tx_buf[i] = payload[i]
        i += 1
    ep.tx_len = length
    ep.tx_pos = 0
    ep.tx_sn = 0
    ep.tx_state = ISOTP_TX_FIRST
    ep.tx_timer = ep.cfg.n_as_ms
    ep.ind = 0
    return ISOTP_OK


def _pad(ep: Isotp, out, n: int) -> int:
    """Pad ``out[:n]`` with the config's byte to :func:`isotp_padded_length`; return the CAN_DL."""
    can_dl = isotp_padded_length(n)
    while n < can_dl:
        out[n] = ep.cfg.padding
        n += 1
    return can_dl


def _tx_flow_control(ep: Isotp, out) -> tuple[int, int]:
    out[0] = (ISOTP_PCI_FC << 4) | ep.rx_fs
    out[1] = ep.cfg.block_size
    out[2] = ep.cfg.st_min
    can_dl = _pad(ep, out, 3)
    if ep.rx_fs == ISOTP_FS_CTS:
        ep.rx_state = ISOTP_RX_CF
        ep.rx_timer = ep.cfg.n_cr_ms
    else:
        ep.rx_state = ISOTP_RX_IDLE  # the OVFLW was indicated with the first frame
        ep.rx_timer = 0
    return 0, can_dl


def _tx_copy(ep: Isotp, out, offset: int, n: int) -> None:
    i = 0
    while i < n:
        out[offset + i] = ep.tx_buf[ep.tx_pos + i]
        i += 1
    ep.tx_pos += n


def _tx_first(ep: Isotp, out) -> tuple[int, int]:
    length = ep.tx_len
    if length <= 7:
        out[0] = length
        _tx_copy(ep, out, 1, length)
        ep.tx_state = ISOTP_TX_IDLE
        ep.tx_timer = 0
        return ISOTP_IND_TX_OK, _pad(ep, out, 1 + length)
    if length <= ep.cfg.tx_dl - 2:
        out[0] = 0
        out[1] = length
        _tx_copy(ep, out, 2, length)
        ep.tx_state = ISOTP_TX_IDLE
        ep.tx_timer = 0
        return ISOTP_IND_TX_OK, _pad(ep, out, 2 + length)
    out[0] = (ISOTP_PCI_FF << 4) | (length >> 8)
    out[1] = length & 0xFF
    _tx_copy(ep, out, 2, ep.cfg.tx_dl - 2)
    ep.tx_sn = 1
    ep.tx_state = ISOTP_TX_WAIT_FC
    ep.tx_timer = ep.cfg.n_bs_ms
    return 0, ep.cfg.tx_dl


def _tx_consecutive(ep: Isotp, out) -> tuple[int, int]:
    n = ep.tx_len - ep.tx_pos
    if n > ep.cfg.tx_dl - 1:
        n = ep.cfg.tx_dl - 1
    out[0] = (ISOTP_PCI_CF << 4) | ep.tx_sn
    _tx_copy(ep, out, 1, n)
    can_dl = _pad(ep, out, 1 + n)
    ep.tx_sn = (ep.tx_sn + 1) & 0x0F
    if ep.tx_pos == ep.tx_len:
        ep.tx_state = ISOTP_TX_IDLE
        ep.tx_timer = 0
        return ISOTP_IND_TX_OK, can_dl
    if ep.tx_bs != 0:
        ep.tx_bs_left -= 1
        if ep.tx_bs_left == 0:
            ep.tx_state = ISOTP_TX_WAIT_FC
            ep.tx_timer = ep.cfg.n_bs_ms
            return 0, can_dl
    if ep.tx_stmin == 0:
        ep.tx_timer = ep.cfg.n_as_ms  # the next CF is due at once
    else:
        ep.tx_state = ISOTP_TX_GAP
        ep.tx_gap = ep.tx_stmin
        ep.tx_timer = 0
    return 0, can_dl


def isotp_tx_frame(ep: Isotp, out) -> tuple[int, int]:
    """The next frame to send on the response identifier, written into ``out`` (64 bytes, the
    bytes after the frame zeroed); returns ``(indications, CAN_DL)``, CAN_DL 0 for none."""
    i = 0
    while i < ISOTP_CAN_DL_MAX:
        out[i] = 0
        i += 1
    if ep.rx_state == ISOTP_RX_FC:
        ind, can_dl = _tx_flow_control(ep, out)
    elif ep.tx_state == ISOTP_TX_FIRST:
        ind, can_dl = _tx_first(ep, out)
    elif ep.tx_state == ISOTP_TX_CF:
        ind, can_dl = _tx_consecutive(ep, out)
    else:
        ind, can_dl = 0, 0
    ep.ind = ind
    return ind, can_dl
