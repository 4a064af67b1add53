"""The ECU's A2L (ASAM MCD-2 MC, ASAP2 1.71): its memory as measurement and calibration tools read it.

:func:`a2l_text` writes, from the firmware's own description of its memory and nothing else:

* ``MOD_COMMON``: little-endian (``BYTE_ORDER MSB_LAST``), natural alignment (the Cortex-M4's).
* ``MOD_PAR``: the memory segments of ``firmware_py/xcp_map.py``: ``ecu_state`` (RAM, the
  measurements) and ``ecu_cal`` (the calibration block in flash) with its two XCP pages,
  working (page 0, RAM, initialised from the reference page) and reference (page 1, flash, read
  only), and the
  working page's RAM address as the segment's ``ADDRESS_MAPPING``.
* ``MEASUREMENT``: every scalar and array of ``ecu_state_t`` but its pointers
  (:func:`hil.twin.xcp_memory.fields`, the target's layout from ``C_TYPES``), at
  ``ECU_STATE_ADDR`` plus its offset; arrays with ``MATRIX_DIM`` (a 2-D C array flattened,
  row-major, as its long identifier says); ``SYMBOL_LINK`` the harness's symbol and offset.
* ``CHARACTERISTIC``: every field of ``ecu_cal_t`` at ``ECU_CAL_REF_ADDR`` plus its offset: a
  ``VALUE`` per scalar, a ``VAL_BLK`` per array, the name as ``ASCII``, the damper map
  ``force_mn`` as a ``MAP`` on two ``AXIS_PTS`` (``velocity_raw``, x; ``current_ma``, y: the
  block's ``num_velocity`` and ``num_curves`` used points, ``FIX_NO_AXIS_PTS``), its values
  packed row by row (curve k's row at k * num_velocity, x fastest: ``ROW_DIR``). The layout
  fields (``format_version``, the maxima and counts, ``cal_id``) are ``READ_ONLY``.
* ``COMPU_METHOD``: ``RAT_FUNC`` per scaling of ``firmware_py/physical.py`` (raw = phys * den /
  num), ``IDENTICAL`` for raw fields, ``TAB_VERB`` on ``COMPU_VTAB`` ``ecu_state`` for the state.
* ``GROUP``: ``ecu_state`` (every measurement) and ``ecu_cal`` (every characteristic and axis).
* ``IF_DATA XCP``: the protocol layer, DAQ with the "1ms" event, PAG, and XCP on CAN FD with
  the identifiers of ``firmware_py/messages.py`` and the bus's bit rates (``hil/bus/load.py``);
  an ``A2ML`` block declares exactly the IF_DATA written here, a subset of the ASAM XCP AML's
  grammar with its keywords.

The text has no time stamp: the same firmware and calibration give the same bytes, so the
committed ``dbc/ecu.a2l`` is checked for staleness by comparison (``tests/test_a2l.py``).
"""

from __future__ import annotations

from pathlib import Path

from firmware_py import physical, xcp_map
from firmware_py.ecu_cal import ECU_CAL_MAX_CURVES, ECU_CAL_MAX_VELOCITY, EcuCal
from firmware_py.messages import XCP_CMD_FRAME_ID, XCP_RES_FRAME_ID
from firmware_py.version import ECU_FW_MAJOR, ECU_FW_MINOR, ECU_FW_PATCH
from firmware_py.xcp import (
    XCP_DAQ_LISTS_MAX,
    XCP_EVENT_1MS,
    XCP_EVENT_CHANNELS,
    XCP_MAX_CTO,
    XCP_MAX_DTO,
    XCP_ODT_ENTRY_SIZE_MAX,
)
from hil.bus.load import DATA_BITRATE_DEFAULT, NOMINAL_BITRATE_DEFAULT
from hil.errors import InputError
from hil.twin.xcp_memory import Field, fields, target_size

#: The first line of every file ``hil a2l`` writes: what it may overwrite.
MARKER = "/* ECU description written by hil a2l"
ASAP2_VERSION = (1, 71)

# The A2L's XCP parameters: the slave's own (firmware_py/xcp.py) where it has them; the AML's
# protocol and transport layer versions name the keyword set (XCP 1.4's; XCP on CAN FD needs 1.2+).
XCP_PROTOCOL_VERSION = 0x0104
XCP_TRANSPORT_VERSION = 0x0104
XCP_TIMEOUTS_MS = (1000, 200, 200, 200, 200, 200, 200)  # T1..T7
XCP_EVENT_NAME = "1ms"
XCP_EVENT_CYCLE = 1
XCP_EVENT_TIME_UNIT = 6  # 1 ms
XCP_EVENT_PRIORITY = 0
XCP_TIMESTAMP_TICKS = 1  # DWORD time stamps in 1 ms units: the task's tick
CAN_FD_MAX_DLC = 64
#: The optional commands the slave answers (OPTIONAL_CMD; CONNECT, DISCONNECT, GET_STATUS and
#: SYNCH are every slave's).
XCP_OPTIONAL_COMMANDS = (
    "GET_COMM_MODE_INFO",
    "GET_ID",
    "SET_MTA",
    "UPLOAD",
    "SHORT_UPLOAD",
    "DOWNLOAD",
    "SET_CAL_PAGE",
    "GET_CAL_PAGE",
    "GET_PAG_PROCESSOR_INFO",
    "COPY_CAL_PAGE",
    "SET_DAQ_PTR",
    "WRITE_DAQ",
    "SET_DAQ_LIST_MODE",
    "GET_DAQ_LIST_MODE",
    "START_STOP_DAQ_LIST",
    "START_STOP_SYNCH",
    "GET_DAQ_CLOCK",
    "GET_DAQ_PROCESSOR_INFO",
    "GET_DAQ_RESOLUTION_INFO",
    "GET_DAQ_EVENT_INFO",
    "FREE_DAQ",
    "ALLOC_DAQ",
    "ALLOC_ODT",
    "ALLOC_ODT_ENTRY",
)

_A2L_TYPES = {
    "bool": "UBYTE",
    "uint8_t": "UBYTE",
    "int8_t": "SBYTE",
    "uint16_t": "UWORD",
    "int16_t": "SWORD",
    "uint32_t": "ULONG",
    "int32_t": "SLONG",
    "uint64_t": "A_UINT64",
    "int64_t": "A_INT64",
}

A2ML = """    /begin A2ML
      /* The IF_DATA XCP of this file: a subset of the ASAM XCP AML (its keywords and order). */
      struct Protocol_Layer {
        uint; uint; uint; uint; uint; uint; uint; uint;   /* version, T1..T7 [ms] */
        uchar; uint;                                      /* MAX_CTO, MAX_DTO */
        enum { "BYTE_ORDER_MSB_LAST" = 0, "BYTE_ORDER_MSB_FIRST" = 1 };
        enum { "ADDRESS_GRANULARITY_BYTE" = 1, "ADDRESS_GRANULARITY_WORD" = 2,
               "ADDRESS_GRANULARITY_DWORD" = 4 };
        taggedstruct {
          ("OPTIONAL_CMD" enum { "GET_COMM_MODE_INFO" = 0xFB, "GET_ID" = 0xFA, "SET_MTA" = 0xF6,
             "UPLOAD" = 0xF5, "SHORT_UPLOAD" = 0xF4, "DOWNLOAD" = 0xF0, "SET_CAL_PAGE" = 0xEB,
             "GET_CAL_PAGE" = 0xEA, "GET_PAG_PROCESSOR_INFO" = 0xE9, "COPY_CAL_PAGE" = 0xE4,
             "SET_DAQ_PTR" = 0xE2, "WRITE_DAQ" = 0xE1, "SET_DAQ_LIST_MODE" = 0xE0,
             "GET_DAQ_LIST_MODE" = 0xDF, "START_STOP_DAQ_LIST" = 0xDE, "START_STOP_SYNCH" = 0xDD,
             "GET_DAQ_CLOCK" = 0xDC, "GET_DAQ_PROCESSOR_INFO" = 0xDA,
             "GET_DAQ_RESOLUTION_INFO" = 0xD9, "GET_DAQ_EVENT_INFO" = 0xD7, "FREE_DAQ" = 0xD6,
             "ALLOC_DAQ" = 0xD5, "ALLOC_ODT" = 0xD4, "ALLOC_ODT_ENTRY" = 0xD3 })*;
        };
      };
      struct Daq {
        enum { "STATIC" = 0, "DYNAMIC" = 1 };
        uint; uint; uchar;                                /* MAX_DAQ, MAX_EVENT_CHANNEL, MIN_DAQ */
        enum { "OPTIMISATION_TYPE_DEFAULT" = 0 };
        enum { "ADDRESS_EXTENSION_FREE" = 0, "ADDRESS_EXTENSION_ODT" = 1,
               "ADDRESS_EXTENSION_DAQ" = 3 };
        enum { "IDENTIFICATION_FIELD_TYPE_ABSOLUTE" = 0 };
        enum { "GRANULARITY_ODT_ENTRY_SIZE_DAQ_BYTE" = 1 };
        uchar;                                            /* MAX_ODT_ENTRY_SIZE_DAQ */
        enum { "NO_OVERLOAD_INDICATION" = 0, "OVERLOAD_INDICATION_PID" = 1,
               "OVERLOAD_INDICATION_EVENT" = 2 };
        taggedstruct {
          block "TIMESTAMP_SUPPORTED" struct {
            uint;                                         /* ticks per unit */
            enum { "NO_TIME_STAMP" = 0, "SIZE_BYTE" = 1, "SIZE_WORD" = 2, "SIZE_DWORD" = 4 };
            enum { "UNIT_1NS" = 0, "UNIT_10NS" = 1, "UNIT_100NS" = 2, "UNIT_1US" = 3,
                   "UNIT_10US" = 4, "UNIT_100US" = 5, "UNIT_1MS" = 6, "UNIT_10MS" = 7,
                   "UNIT_100MS" = 8, "UNIT_1S" = 9 };
            taggedstruct { "TIMESTAMP_FIXED"; };
          };
          (block "EVENT" struct {
            char[101]; char[9]; uint;                     /* name, short name, channel */
            enum { "DAQ" = 1, "STIM" = 2, "DAQ_STIM" = 3 };
            uchar; uchar; uchar; uchar;                   /* MAX_DAQ_LIST, cycle, unit, priority */
          })*;
        };
      };
      struct Pag {
        uchar;                                            /* MAX_SEGMENTS */
        taggedstruct { "FREEZE_SUPPORTED"; };
      };
      struct Segment {
        uchar; uchar; uchar; uchar; uchar;  /* number, pages, extension, compression, encryption */
        taggedstruct {
          (block "PAGE" struct {
            uchar;                                        /* page number */
            enum { "ECU_ACCESS_NOT_ALLOWED" = 0, "ECU_ACCESS_WITHOUT_XCP_ONLY" = 1,
                   "ECU_ACCESS_WITH_XCP_ONLY" = 2, "ECU_ACCESS_DONT_CARE" = 3 };
            enum { "XCP_READ_ACCESS_NOT_ALLOWED" = 0, "XCP_READ_ACCESS_WITHOUT_ECU_ONLY" = 1,
                   "XCP_READ_ACCESS_WITH_ECU_ONLY" = 2, "XCP_READ_ACCESS_DONT_CARE" = 3 };
            enum { "XCP_WRITE_ACCESS_NOT_ALLOWED" = 0, "XCP_WRITE_ACCESS_WITHOUT_ECU_ONLY" = 1,
                   "XCP_WRITE_ACCESS_WITH_ECU_ONLY" = 2, "XCP_WRITE_ACCESS_DONT_CARE" = 3 };
            taggedstruct { "INIT_SEGMENT" uchar; };
          })*;
          (block "ADDRESS_MAPPING" struct { ulong; ulong; ulong; })*;  /* source, destination, length */
        };
      };
      struct CAN_Parameters {
        uint;                                             /* XCP on CAN version */
        taggedstruct {
          "CAN_ID_MASTER" ulong; "CAN_ID_SLAVE" ulong; "BAUDRATE" ulong;
          block "CAN_FD" struct {
            taggedstruct { "MAX_DLC" uint; "CAN_FD_DATA_TRANSFER_BAUDRATE" ulong; };
          };
        };
      };
      block "IF_DATA" taggedunion if_data {
        "XCP" struct {
          taggedstruct {
            block "PROTOCOL_LAYER" struct Protocol_Layer;
            block "SEGMENT" struct Segment;
            block "DAQ" struct Daq;
            block "PAG" struct Pag;
            block "XCP_ON_CAN" struct CAN_Parameters;
          };
        };
      };
    /end A2ML"""


def _number(x: float) -> str:
    """A limit or coefficient, exact for the integers and ratios here (``repr`` of a float)."""
    if float(x).is_integer():
        return str(int(x))
    return repr(float(x))


def _raw_range(c_type: str) -> tuple[int, int]:
    if c_type == "bool":
        return 0, 1
    bits = int("".join(ch for ch in c_type if ch.isdigit()))
    if c_type.startswith("u"):
        return 0, (1 << bits) - 1
    return -(1 << (bits - 1)), (1 << (bits - 1)) - 1


def _ident(name: str) -> str:
    """An A2L identifier of a C designator: ``a[1].b`` stays (ASAP2 1.6+ allows ``[ ]`` and ``.``)."""
    return name


class _Compu:
    """The COMPU_METHODs a file needs, by scaling, named in first-use order."""

    def __init__(self) -> None:
        self.methods: dict[tuple, str] = {}

    def of(self, scaling) -> str:
        if scaling is None:
            return "CM_IDENTICAL"
        if scaling not in self.methods:
            unit, num, den = scaling
            stem = "".join(ch if ch.isalnum() else "_" for ch in unit)
            self.methods[scaling] = f"CM_{stem}_{num}_{den}"
        return self.methods[scaling]

    def blocks(self) -> list[str]:
        out = [
            '    /begin COMPU_METHOD CM_IDENTICAL "raw value" IDENTICAL "%12.0" "" /end COMPU_METHOD',
            '    /begin COMPU_METHOD CM_ecu_state "ECU_STATE_*" TAB_VERB "%4.0" ""',
            "      COMPU_TAB_REF ecu_state",
            "    /end COMPU_METHOD",
        ]
        for (unit, num, den), name in self.methods.items():
            out += [
                f'    /begin COMPU_METHOD {name} "physical = raw * {num} / {den}" RAT_FUNC "%12.6" "{unit}"',
                f"      COEFFS 0 {den} 0 0 0 {num}",
                "    /end COMPU_METHOD",
            ]
        rows = " ".join(f'{value} "{name}"' for value, name in physical.ECU_STATE_NAMES)
        out += [
            f'    /begin COMPU_VTAB ecu_state "ECU state machine" TAB_VERB {len(physical.ECU_STATE_NAMES)}',
            f"      {rows}",
            "    /end COMPU_VTAB",
        ]
        return out


def _limits(c_type: str, scaling) -> tuple[str, str]:
    lo, hi = _raw_range(c_type)
    if scaling is None:
        return str(lo), str(hi)
    _unit, num, den = scaling
    return _number(lo * num / den), _number(hi * num / den)


def _long_name(f: Field) -> str:
    dims = "".join(f"[{d}]" for d in f.dims)
    shape = f" {f.c_type}{dims}, row-major" if len(f.dims) > 1 else ""
    return f"{f.name}{shape}"


def _measurement(f: Field, compu: _Compu) -> list[str]:
    scaling = physical.STATE_SCALING.get(f.name)
    conversion = "CM_ecu_state" if f.name == "state" else compu.of(scaling)
    lo, hi = ("0", "255") if f.name == "state" else _limits(f.c_type, scaling)
    lines = [
        f'    /begin MEASUREMENT ecu_state.{_ident(f.name)} "{_long_name(f)}"',
        f"      {_A2L_TYPES[f.c_type]} {conversion} 0 0 {lo} {hi}",
        f"      ECU_ADDRESS 0x{xcp_map.ECU_STATE_ADDR + f.offset:08X}",
    ]
    if f.dims:
        lines.append(f"      MATRIX_DIM {f.count} 1 1")
    lines += [
        f'      SYMBOL_LINK "{xcp_map.ECU_STATE_SYMBOL}" {f.offset}',
        "    /end MEASUREMENT",
    ]
    return lines


_LAYOUT_FIELDS = ("format_version", "max_velocity", "max_curves", "num_velocity", "num_curves", "cal_id")
_MAP_AXES = {"velocity_raw": ("num_velocity", "X"), "current_ma": ("num_curves", "Y")}


def _record_layouts(names) -> list[str]:
    out = []
    for name in sorted(names):
        kind, rest = name.split("_", 1)[1].split("_", 1)
        if kind == "VALUE":
            out += [
                f"    /begin RECORD_LAYOUT {name}",
                f"      FNC_VALUES 1 {rest} ROW_DIR DIRECT",
                "    /end RECORD_LAYOUT",
            ]
        else:  # AXIS: RL_AXIS_<type>_<n>
            a2l_type, count = rest.rsplit("_", 1)
            out += [
                f"    /begin RECORD_LAYOUT {name}",
                f"      AXIS_PTS_X 1 {a2l_type} INDEX_INCR DIRECT",
                f"      FIX_NO_AXIS_PTS_X {count}",
                "    /end RECORD_LAYOUT",
            ]
    return out


def _characteristics(block: EcuCal, compu: _Compu, layouts: set) -> list[str]:
    out = []
    cal_fields = {f.name: f for f in fields(EcuCal.C_TYPE_NAME)}
    for f in cal_fields.values():
        address = f"0x{xcp_map.ECU_CAL_REF_ADDR + f.offset:08X}"
        a2l_type = _A2L_TYPES[f.c_type]
        scaling = physical.CAL_SCALING.get(f.name)
        conversion = compu.of(scaling)
        lo, hi = _limits(f.c_type, scaling)
        value_layout = f"RL_VALUE_{a2l_type}"
        if f.name in _MAP_AXES:
            count_field, axis = _MAP_AXES[f.name]
            count = getattr(block, count_field)
            layout = f"RL_AXIS_{a2l_type}_{count}"
            layouts.add(layout)
            out += [
                f"    /begin AXIS_PTS ecu_cal.{f.name}"
                f' "damper map {axis} axis: {count} of {f.count} points used"',
                f"      {address} NO_INPUT_QUANTITY {layout} 0 {conversion} {count} {lo} {hi}",
                "    /end AXIS_PTS",
            ]
            continue
        layouts.add(value_layout)
        if f.name == "force_mn":
            x_count, y_count = block.num_velocity, block.num_curves
            vel = cal_fields["velocity_raw"]
            cur = cal_fields["current_ma"]
            out += [
                "    /begin CHARACTERISTIC ecu_cal.force_mn"
                f' "damper map: force of curve k (y) at velocity j (x), row k at k * {x_count}"',
                f"      MAP {address} {value_layout} 0 {conversion} {lo} {hi}",
            ]
            for axis_field, count in ((vel, x_count), (cur, y_count)):
                axis_scaling = physical.CAL_SCALING.get(axis_field.name)
                alo, ahi = _limits(axis_field.c_type, axis_scaling)
                out += [
                    "      /begin AXIS_DESCR COM_AXIS NO_INPUT_QUANTITY"
                    f" {compu.of(axis_scaling)} {count} {alo} {ahi}",
                    f"        AXIS_PTS_REF ecu_cal.{axis_field.name}",
                    "      /end AXIS_DESCR",
                ]
            out.append("    /end CHARACTERISTIC")
            continue
        if f.name == "name":
            out += [
                '    /begin CHARACTERISTIC ecu_cal.name "calibration name, ASCII, NUL-padded"',
                f"      ASCII {address} {value_layout} 0 NO_COMPU_METHOD 0 255",
                f"      NUMBER {f.count}",
                "    /end CHARACTERISTIC",
            ]
            continue
        kind = "VAL_BLK" if f.dims else "VALUE"
        out += [
            f'    /begin CHARACTERISTIC ecu_cal.{f.name} "{_long_name(f)}"',
            f"      {kind} {address} {value_layout} 0 {conversion} {lo} {hi}",
        ]
        if f.dims:
            out.append(f"      MATRIX_DIM {f.count} 1 1")
        if f.name in _LAYOUT_FIELDS:
            out.append("      READ_ONLY")
        out.append("    /end CHARACTERISTIC")
    return out


def _if_data_module() -> list[str]:
    t = " ".join(str(x) for x in XCP_TIMEOUTS_MS)
    return [
        "    /begin IF_DATA XCP",
        "      /begin PROTOCOL_LAYER",
        f"        0x{XCP_PROTOCOL_VERSION:04X} {t} {XCP_MAX_CTO} {XCP_MAX_DTO}",
        "        BYTE_ORDER_MSB_LAST ADDRESS_GRANULARITY_BYTE",
        *(f"        OPTIONAL_CMD {cmd}" for cmd in XCP_OPTIONAL_COMMANDS),
        "      /end PROTOCOL_LAYER",
        "      /begin DAQ",
        f"        DYNAMIC {XCP_DAQ_LISTS_MAX} {XCP_EVENT_CHANNELS} 0",
        "        OPTIMISATION_TYPE_DEFAULT ADDRESS_EXTENSION_FREE",
        "        IDENTIFICATION_FIELD_TYPE_ABSOLUTE GRANULARITY_ODT_ENTRY_SIZE_DAQ_BYTE",
        f"        {XCP_ODT_ENTRY_SIZE_MAX}",
        "        OVERLOAD_INDICATION_EVENT",
        f"        /begin TIMESTAMP_SUPPORTED {XCP_TIMESTAMP_TICKS} SIZE_DWORD UNIT_1MS",
        "        /end TIMESTAMP_SUPPORTED",
        f'        /begin EVENT "{XCP_EVENT_NAME}" "{XCP_EVENT_NAME}" {XCP_EVENT_1MS} DAQ 255'
        f" {XCP_EVENT_CYCLE} {XCP_EVENT_TIME_UNIT} {XCP_EVENT_PRIORITY}",
        "        /end EVENT",
        "      /end DAQ",
        f"      /begin PAG {xcp_map.XCP_CAL_NUM_SEGMENTS}",
        "      /end PAG",
        f"      /begin XCP_ON_CAN 0x{XCP_TRANSPORT_VERSION:04X}",
        f"        CAN_ID_MASTER 0x{XCP_CMD_FRAME_ID:X} CAN_ID_SLAVE 0x{XCP_RES_FRAME_ID:X}",
        f"        BAUDRATE {NOMINAL_BITRATE_DEFAULT}",
        "        /begin CAN_FD",
        f"          MAX_DLC {CAN_FD_MAX_DLC} CAN_FD_DATA_TRANSFER_BAUDRATE {DATA_BITRATE_DEFAULT}",
        "        /end CAN_FD",
        "      /end XCP_ON_CAN",
        "    /end IF_DATA",
    ]


def _names(lines, keywords) -> list[str]:
    out = []
    for line in lines:
        words = line.split()
        if len(words) > 2 and words[0] == "/begin" and words[1] in keywords:
            out.append(words[2])
    return out


def _groups(measurements, characteristics) -> list[str]:
    """Two root groups, the state's measurements and the block's characteristics (a tool's tree)."""
    out = ['    /begin GROUP ecu_state "ecu_state_t: the measurements" ROOT', "      /begin REF_MEASUREMENT"]
    out += [f"        {name}" for name in _names(measurements, ("MEASUREMENT",))]
    out += ["      /end REF_MEASUREMENT", "    /end GROUP"]
    out += [
        '    /begin GROUP ecu_cal "ecu_cal_t: the calibration block" ROOT',
        "      /begin REF_CHARACTERISTIC",
    ]
    out += [f"        {name}" for name in _names(characteristics, ("CHARACTERISTIC", "AXIS_PTS"))]
    out += ["      /end REF_CHARACTERISTIC", "    /end GROUP"]
    return out


def _pages(seg: int) -> list[str]:
    """The segment's two pages in page-number order: the working page (RAM, initialised from the
    segment) and the reference page (flash, not writable)."""
    access = " ECU_ACCESS_DONT_CARE XCP_READ_ACCESS_DONT_CARE"
    pages = {
        xcp_map.XCP_CAL_PAGE_WORKING: f"{access} XCP_WRITE_ACCESS_DONT_CARE INIT_SEGMENT {seg}",
        xcp_map.XCP_CAL_PAGE_REFERENCE: f"{access} XCP_WRITE_ACCESS_NOT_ALLOWED",
    }
    out = []
    for page in sorted(pages):
        out += [f"            /begin PAGE {page}{pages[page]}", "            /end PAGE"]
    return out


def _mod_par(cal_size: int, state_size: int) -> list[str]:
    ref, work = xcp_map.ECU_CAL_REF_ADDR, xcp_map.ECU_CAL_WORK_ADDR
    seg = xcp_map.XCP_CAL_SEGMENT
    return [
        '    /begin MOD_PAR "memory map: firmware_py/xcp_map.py"',
        "      NO_OF_INTERFACES 1",
        f'      /begin MEMORY_SEGMENT ecu_state "ecu_state_t, the ECU state"'
        f" VARIABLES RAM INTERN 0x{xcp_map.ECU_STATE_ADDR:08X} 0x{state_size:X} -1 -1 -1 -1 -1",
        "      /end MEMORY_SEGMENT",
        f'      /begin MEMORY_SEGMENT ecu_cal "ecu_cal_t, the calibration block: reference page in flash"'
        f" DATA FLASH INTERN 0x{ref:08X} 0x{cal_size:X} -1 -1 -1 -1 -1",
        "        /begin IF_DATA XCP",
        f"          /begin SEGMENT {seg} {xcp_map.XCP_CAL_NUM_PAGES} {xcp_map.XCP_ADDR_EXT} 0 0",
        *_pages(seg),
        f"            /begin ADDRESS_MAPPING 0x{ref:08X} 0x{work:08X} 0x{cal_size:X}",
        "            /end ADDRESS_MAPPING",
        "          /end SEGMENT",
        "        /end IF_DATA",
        "      /end MEMORY_SEGMENT",
        "    /end MOD_PAR",
    ]


def a2l_text(block: EcuCal, calibration_name: str) -> str:
    """The A2L of the firmware on ``block`` (its used map points; every address is the map's).

    :class:`~hil.errors.InputError` (one line) for a block of other layout maxima than the
    default build's, whose ``ecu_cal_t`` (``C_TYPES``) the addresses describe.
    """
    if (block.max_velocity, block.max_curves) != (ECU_CAL_MAX_VELOCITY, ECU_CAL_MAX_CURVES):
        raise InputError(
            f"calibration {calibration_name}: layout maxima {block.max_velocity} x {block.max_curves}, "
            f"the memory map describes the build's {ECU_CAL_MAX_VELOCITY} x {ECU_CAL_MAX_CURVES}"
        )
    compu = _Compu()
    layouts: set = set()
    measurements = []
    for f in fields("ecu_state_t"):
        if not f.is_pointer:
            measurements += _measurement(f, compu)
    characteristics = _characteristics(block, compu, layouts)
    version = f"{ECU_FW_MAJOR}.{ECU_FW_MINOR}.{ECU_FW_PATCH}"
    name = bytes(block.name).rstrip(b"\0").decode("ascii", "replace")
    lines = [
        f"{MARKER} (hil/port/a2l.py) from firmware_py: firmware {version}, calibration",
        f"   {calibration_name} ({name}, cal_id 0x{block.cal_id:08X}). Regenerate, do not edit. */",
        f"ASAP2_VERSION {ASAP2_VERSION[0]} {ASAP2_VERSION[1]}",
        '/begin PROJECT mr_suspension_hil "semi-active suspension damper ECU"',
        '  /begin HEADER "the damper ECU on the Cortex-M4 target"',
        f'    VERSION "{version}"',
        "  /end HEADER",
        f'  /begin MODULE damper_ecu "damper ECU, firmware {version}, calibration {calibration_name}"',
        A2ML,
        '    /begin MOD_COMMON "Cortex-M4, little-endian, natural alignment"',
        "      BYTE_ORDER MSB_LAST",
        "      ALIGNMENT_BYTE 1",
        "      ALIGNMENT_WORD 2",
        "      ALIGNMENT_LONG 4",
        "      ALIGNMENT_INT64 8",
        "    /end MOD_COMMON",
        *_mod_par(target_size(EcuCal.C_TYPE_NAME), target_size("ecu_state_t")),
        *_if_data_module(),
        *measurements,
        *characteristics,
        *compu.blocks(),
        *_record_layouts(layouts),
        *_groups(measurements, characteristics),
        "  /end MODULE",
        "/end PROJECT",
        "",
    ]
    return "\n".join(lines)


def written_by_us(path: Path) -> bool:
    """True when ``path`` is absent, not a regular file, or a file ``hil a2l`` wrote (its first line)."""
    path = Path(path)
    if not path.is_file():
        return True
    with open(path, "rb") as f:
        return f.read(len(MARKER)) == MARKER.encode()
