"""The A2L and the memory map: pya2l reads the committed file back, the Cortex-M4 ELF (symbols and
DWARF) has every object and member where the file says, and the three ECU forms (the Python
firmware's image, the host C library, also under UBSan, and the emulated Cortex-M4) answer every
access alike."""

from __future__ import annotations

import ctypes
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_py import physical, xcp_map
from firmware_py.ecu import ecu_init, ecu_step
from firmware_py.ecu_cal import ECU_INIT_E_CAL_CRC, EcuCal, ecu_cal_check, ecu_cal_image
from firmware_py.xcp import (
    XCP_ERR_MODE_NOT_VALID,
    XCP_ERR_PAGE_NOT_VALID,
    XCP_ERR_SEGMENT_NOT_VALID,
    XCP_ERR_WRITE_PROTECTED,
    XCP_PAGE_MODE_ALL,
    XCP_PAGE_MODE_ECU,
    XCP_PAGE_MODE_XCP,
)
from firmware_py.xcp import XCP_OK as XCP_ERR_OK
from hil.cli.main import main as hil_main
from hil.errors import InputError
from hil.port import a2l, vectors, xcp_map_c
from hil.twin import build, pil
from hil.twin.calibration import block_with, load_calibration
from hil.twin.xcp_memory import (
    CXcpApp,
    PilXcpApp,
    PyXcpApp,
    block_of_image,
    fields,
    runs,
    target_size,
)

REPO = Path(__file__).resolve().parent.parent
COMMITTED_A2L = REPO / "dbc" / "ecu.a2l"
A2L_SIZES = {
    "UBYTE": 1,
    "SBYTE": 1,
    "UWORD": 2,
    "SWORD": 2,
    "ULONG": 4,
    "SLONG": 4,
    "A_UINT64": 8,
    "A_INT64": 8,
}
#: pya2l 0.4.0 keeps IF_DATA as generic blocks (an A2ML block is parsed into a tree of its own,
#: not applied) and warns at every block inside one; nothing else may warn.
IF_DATA_BLOCKS = {
    "SEGMENT",
    "PAGE",
    "ADDRESS_MAPPING",
    "PROTOCOL_LAYER",
    "DAQ",
    "TIMESTAMP_SUPPORTED",
    "EVENT",
    "PAG",
    "XCP_ON_CAN",
    "CAN_FD",
}
TICKS = 300
CHUNK = 200  # bytes per access: within the PIL harness's buffer


# --- the committed files -------------------------------------------------------------------


def test_the_committed_a2l_is_what_hil_a2l_writes():
    block = load_calibration("paper").block
    assert COMMITTED_A2L.read_text() == a2l.a2l_text(block, "paper"), "regenerate: hil a2l --out dbc/ecu.a2l"


def test_the_committed_xcp_map_header_is_generated():
    assert xcp_map_c.OUT.read_text() == xcp_map_c.header(), "regenerate: python -m hil.port.xcp_map_c"


def test_the_objects_fit_their_rooms_and_the_scalings_name_fields():
    assert target_size("ecu_state_t") <= xcp_map.ECU_STATE_ROOM
    assert target_size(EcuCal.C_TYPE_NAME) <= xcp_map.ECU_CAL_WORK_ROOM
    assert target_size(EcuCal.C_TYPE_NAME) <= xcp_map.CAL_FLASH_LENGTH
    assert (
        xcp_map.ECU_CAL_WORK_ADDR + xcp_map.ECU_CAL_WORK_ROOM
        == xcp_map.XCP_RAM_ORIGIN + xcp_map.XCP_RAM_LENGTH
    )
    state = {f.name for f in fields("ecu_state_t") if not f.is_pointer}
    cal = {f.name for f in fields(EcuCal.C_TYPE_NAME)}
    assert set(physical.STATE_SCALING) <= state
    assert set(physical.CAL_SCALING) <= cal
    assert all(
        den > 0 and num > 0
        for _u, num, den in (*physical.STATE_SCALING.values(), *physical.CAL_SCALING.values())
    )


@pytest.mark.parametrize("name", ["paper", "vehicle"])
def test_a_page_image_gives_its_block_back(name):
    block = load_calibration(name).block
    image = bytes(ecu_cal_image(block))
    again = block_of_image(image)
    assert bytes(ecu_cal_image(again)) == image
    assert ecu_cal_check(again) == 0
    assert again.force_mn == block.force_mn and again.plane_gain == block.plane_gain
    with pytest.raises(ValueError, match="B page"):
        block_of_image(image[:-1])


def test_a_block_of_other_maxima_is_refused():
    block = block_with(load_calibration("paper").block, max_curves=64)
    with pytest.raises(InputError, match="64") as info:
        a2l.a2l_text(block, "wide")
    assert "\n" not in str(info.value)


# --- pya2l ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tree():
    from pya2l.parser import A2lParser

    with A2lParser() as parser:
        root = parser.tree_from_a2l(COMMITTED_A2L.read_bytes())
        warnings = list(parser.warnings)
    return root.PROJECT.MODULE[0], warnings


def test_pya2l_parses_it_with_no_error(tree):
    module, warnings = tree
    assert module.Name.Value == "damper_ecu"
    for warning in warnings:
        _where, block, rest = warning.split(" ", 2)
        assert block in IF_DATA_BLOCKS and rest.startswith("may be used at most once"), warning


def _dim(node) -> int:
    return 1 if node.MATRIX_DIM.is_none else node.MATRIX_DIM.XDim.Value * node.MATRIX_DIM.YDim.Value


def test_every_measurement_is_a_field_of_the_state_at_its_address(tree):
    module, _ = tree
    want = {
        f"ecu_state.{f.name}": (xcp_map.ECU_STATE_ADDR + f.offset, f.size)
        for f in fields("ecu_state_t")
        if not f.is_pointer
    }
    got = {
        m.Name.Value: (m.ECU_ADDRESS.Address.Value, A2L_SIZES[m.DataType.Value] * _dim(m))
        for m in module.MEASUREMENT
    }
    assert got == want
    symbol = {
        m.Name.Value: (m.SYMBOL_LINK.SymbolName.Value, m.SYMBOL_LINK.Offset.Value) for m in module.MEASUREMENT
    }
    assert symbol["ecu_state.current_ma"] == (
        xcp_map.ECU_STATE_SYMBOL,
        want["ecu_state.current_ma"][0] - xcp_map.ECU_STATE_ADDR,
    )


def test_every_characteristic_is_a_field_of_the_block_at_its_address(tree):
    module, _ = tree
    block = load_calibration("paper").block
    layouts = {r.Name.Value: r for r in module.RECORD_LAYOUT}
    want = {f"ecu_cal.{f.name}": (xcp_map.ECU_CAL_REF_ADDR + f.offset, f) for f in fields(EcuCal.C_TYPE_NAME)}
    got = {}
    for c in module.CHARACTERISTIC:
        element = A2L_SIZES[layouts[c.Deposit.Value].FNC_VALUES.DataType.Value]
        if c.Type == "MAP":
            count = block.num_velocity * block.num_curves  # packed: the used points only
            assert [d.MaxAxisPoints.Value for d in c.AXIS_DESCR] == [block.num_velocity, block.num_curves]
        elif c.Type == "ASCII":
            count = c.NUMBER.Number.Value
        else:
            count = _dim(c)
        got[c.Name.Value] = (c.Address.Value, element * count)
    for p in module.AXIS_PTS:
        layout = layouts[p.DepositR.Value]
        got[p.Name.Value] = (
            p.Address.Value,
            A2L_SIZES[layout.AXIS_PTS_X.DataType.Value] * p.MaxAxisPoints.Value,
        )
    assert set(got) == set(want)
    for name, (address, size) in got.items():
        want_address, f = want[name]
        assert address == want_address, name
        used = {"ecu_cal.force_mn": block.num_velocity * block.num_curves * 4}
        used["ecu_cal.velocity_raw"] = block.num_velocity * 2
        used["ecu_cal.current_ma"] = block.num_curves * 2
        assert size == used.get(name, f.size), name
        assert size <= f.size, name


def test_the_groups_hold_every_object(tree):
    module, _ = tree
    groups = {g.GroupName.Value: g for g in module.GROUP}
    measurements = [i.Value for i in groups["ecu_state"].REF_MEASUREMENT.Identifier]
    assert measurements == [m.Name.Value for m in module.MEASUREMENT]
    characteristics = {i.Value for i in groups["ecu_cal"].REF_CHARACTERISTIC.Identifier}
    assert characteristics == {c.Name.Value for c in [*module.CHARACTERISTIC, *module.AXIS_PTS]}


def test_the_compu_methods_are_the_scalings(tree):
    module, _ = tree
    methods = {m.Name.Value: m for m in module.COMPU_METHOD}
    for c in module.CHARACTERISTIC:
        name = c.Name.Value.split(".", 1)[1]
        scaling = physical.CAL_SCALING.get(name)
        method = methods.get(c.Conversion.Value)
        if scaling is None:
            assert c.Conversion.Value in ("CM_IDENTICAL", "NO_COMPU_METHOD"), name
            continue
        unit, num, den = scaling
        coeffs = method.COEFFS
        assert method.ConversionType == "RAT_FUNC" and method.Unit.Value == unit
        assert (coeffs.A.Value, coeffs.B.Value, coeffs.C.Value) == (0, den, 0), name
        assert (coeffs.D.Value, coeffs.E.Value, coeffs.F.Value) == (0, 0, num), name
    state = next(m for m in module.MEASUREMENT if m.Name.Value == "ecu_state.state")
    vtab = module.COMPU_VTAB[0]
    assert methods[state.Conversion.Value].COMPU_TAB_REF.ConversionTable.Value == vtab.Name.Value
    pairs = [(int(p.InVal.Value), p.OutVal.Value) for p in vtab.InValOutVal]
    assert pairs == list(physical.ECU_STATE_NAMES)


def _generic(blob) -> dict:
    """``{block name: [values]}`` of a generic IF_DATA block, nested blocks by name too."""
    out = {}

    def walk(node) -> None:
        values = []
        for element in node.Element:
            kind = element.WhichOneof("oneof")
            item = getattr(element, kind)
            if kind == "Generic":
                walk(item)
            else:
                values.append(item.Value)
        out.setdefault(node.Name.Value, []).append(values)

    walk(blob)
    return out


def test_the_xcp_if_data_names_the_bus_and_the_pages(tree):
    from firmware_py.messages import XCP_CMD_FRAME_ID, XCP_RES_FRAME_ID

    module, _ = tree
    blocks = {}
    for blob in module.IF_DATA[0].Blob:
        blocks.update(_generic(blob.Generic))
    can = blocks["XCP_ON_CAN"][0]
    assert can[can.index("CAN_ID_MASTER") + 1] == XCP_CMD_FRAME_ID
    assert can[can.index("CAN_ID_SLAVE") + 1] == XCP_RES_FRAME_ID
    assert blocks["PROTOCOL_LAYER"][0][8:10] == [a2l.XCP_MAX_CTO, a2l.XCP_MAX_DTO]
    assert blocks["EVENT"][0][:3] == [a2l.XCP_EVENT_NAME, a2l.XCP_EVENT_NAME, a2l.XCP_EVENT_1MS]
    segment = next(s for s in module.MOD_PAR.MEMORY_SEGMENT if s.Name.Value == "ecu_cal")
    assert segment.Address.Value == xcp_map.ECU_CAL_REF_ADDR
    assert segment.Size.Value == target_size(EcuCal.C_TYPE_NAME)
    seg = {}
    for blob in segment.IF_DATA[0].Blob:
        seg.update(_generic(blob.Generic))
    assert [p[0] for p in seg["PAGE"]] == [0, 1]
    writable = {p[0]: p[3] for p in seg["PAGE"]}
    assert writable[xcp_map.XCP_CAL_PAGE_REFERENCE] == "XCP_WRITE_ACCESS_NOT_ALLOWED"
    assert writable[xcp_map.XCP_CAL_PAGE_WORKING] == "XCP_WRITE_ACCESS_DONT_CARE"
    size = target_size(EcuCal.C_TYPE_NAME)
    assert seg["ADDRESS_MAPPING"][0] == [xcp_map.ECU_CAL_REF_ADDR, xcp_map.ECU_CAL_WORK_ADDR, size]


# --- the Cortex-M4 ELF: symbols and DWARF -----------------------------------------------------


@pytest.fixture(scope="module")
def elf(c_build_dir) -> Path:
    reason = pil.missing_reason() or build.zig_missing_reason()
    if reason is not None:
        pytest.fail(reason)
    return pil.build_pil_elf(c_build_dir)


def _dwarf_struct(path: Path, typedef: str):
    """The structure DIE behind ``typedef`` in the ELF's DWARF, and a function walking a type DIE
    to ``{designator: (offset, byte size)}`` of its leaves (pointers included)."""
    from elftools.elf.elffile import ELFFile

    f = open(path, "rb")  # noqa: SIM115 - the DIEs read from it lazily; closed by the caller
    dwarf = ELFFile(f).get_dwarf_info()
    found = None
    for cu in dwarf.iter_CUs():
        for die in cu.iter_DIEs():
            if die.tag == "DW_TAG_typedef" and die.attributes.get("DW_AT_name", None) is not None:
                if die.attributes["DW_AT_name"].value == typedef.encode():
                    found = die
                    break
        if found is not None:
            break
    assert found is not None, typedef

    def strip(die):
        while die.tag in ("DW_TAG_typedef", "DW_TAG_const_type", "DW_TAG_volatile_type"):
            die = die.get_DIE_from_attribute("DW_AT_type")
        return die

    def size_of(die) -> int:
        die = strip(die)
        if die.tag == "DW_TAG_array_type":
            n = 1
            for sub in die.iter_children():
                attrs = sub.attributes
                n *= (
                    attrs["DW_AT_count"].value
                    if "DW_AT_count" in attrs
                    else attrs["DW_AT_upper_bound"].value + 1
                )
            return n * size_of(die.get_DIE_from_attribute("DW_AT_type"))
        if die.tag == "DW_TAG_pointer_type" and "DW_AT_byte_size" not in die.attributes:
            return die.cu.header["address_size"]  # 4 on the Cortex-M4
        return die.attributes["DW_AT_byte_size"].value

    def leaves(die, base: int, prefix: str, out: dict) -> dict:
        die = strip(die)
        for member in die.iter_children():
            if member.tag != "DW_TAG_member":
                continue
            name = prefix + member.attributes["DW_AT_name"].value.decode()
            offset = base + member.attributes["DW_AT_data_member_location"].value
            mtype = strip(member.get_DIE_from_attribute("DW_AT_type"))
            if mtype.tag == "DW_TAG_structure_type":
                leaves(mtype, offset, name + ".", out)
            elif mtype.tag == "DW_TAG_array_type":
                element = strip(mtype.get_DIE_from_attribute("DW_AT_type"))
                if element.tag == "DW_TAG_structure_type":
                    step = size_of(element)
                    count = size_of(mtype) // step
                    for i in range(count):
                        leaves(element, offset + i * step, f"{name}[{i}].", out)
                else:
                    out[name] = (offset, size_of(mtype))
            else:
                out[name] = (offset, size_of(mtype))
        return out

    return f, found, leaves


@pytest.mark.parametrize("c_name", ["ecu_state_t", "ecu_cal_t"])
def test_the_dwarf_members_are_the_c_types_layout(elf, c_name):
    f, die, leaves = _dwarf_struct(elf, c_name)
    try:
        dwarf = leaves(die, 0, "", {})
    finally:
        f.close()
    assert dwarf == {fl.name: (fl.offset, fl.size) for fl in fields(c_name)}


def test_the_elf_symbols_are_at_the_map_addresses(elf, tree):
    symbols = pil.elf_symbols(elf)
    assert symbols[xcp_map.ECU_STATE_SYMBOL][:2] == (xcp_map.ECU_STATE_ADDR, target_size("ecu_state_t"))
    size = target_size(EcuCal.C_TYPE_NAME)
    assert symbols[xcp_map.ECU_CAL_WORK_SYMBOL][:2] == (xcp_map.ECU_CAL_WORK_ADDR, size)
    assert symbols[xcp_map.ECU_CAL_REF_SYMBOL][:2] == (xcp_map.ECU_CAL_REF_ADDR, size)
    # every A2L address and size inside the ELF's objects: a measurement in pil_state, a
    # characteristic in ECU_CAL, as the DWARF members say (test above)
    module, _ = tree
    state = {f"ecu_state.{f.name}": f for f in fields("ecu_state_t")}
    base = symbols[xcp_map.ECU_STATE_SYMBOL][0]
    for m in module.MEASUREMENT:
        f = state[m.Name.Value]
        assert m.ECU_ADDRESS.Address.Value == base + f.offset
        assert A2L_SIZES[m.DataType.Value] * _dim(m) == f.size
    cal = {f"ecu_cal.{f.name}": f for f in fields(EcuCal.C_TYPE_NAME)}
    base = symbols[xcp_map.ECU_CAL_REF_SYMBOL][0]
    for c in [*module.CHARACTERISTIC, *module.AXIS_PTS]:
        assert c.Address.Value == base + cal[c.Name.Value].offset


# --- three ECU forms, one memory --------------------------------------------------------------


def _three_forms(c_build_dir, set_name: str, calibration_name: str):
    """The Python, host C (plain and under UBSan) and Cortex-M4 ECUs on one calibration after
    ``TICKS`` ticks of a golden vector set, each with its XCP app; and the emulator."""
    calibration = load_calibration(calibration_name)
    rows = vectors.read_csv(vectors.set_dir(set_name) / vectors.TICKS_FILE)
    stream = [vectors.parse_frames(row["rx"]) for row in rows[:TICKS]]
    py_state = ecu_init(calibration.block)
    twin = build.load_host(c_build_dir, calibration_dir=calibration.c_dir)
    c_state = twin.ecu_init()  # on the library's flash block ECU_CAL: the calibration's
    ubsan = build.load_host(c_build_dir, sanitize=True, calibration_dir=calibration.c_dir)
    ubsan_state = ubsan.ecu_init()
    target = pil.PilTwin(pil.build_pil_elf(c_build_dir, calibration.c_dir))
    m4_state = target.ecu_init()
    for frames in stream:
        ecu_step(py_state, frames)
        twin.ecu_step(c_state, frames)
        ubsan.ecu_step(ubsan_state, frames)
        target.ecu_step(m4_state, frames)
    apps = [PyXcpApp(py_state), CXcpApp(twin, c_state), CXcpApp(ubsan, ubsan_state), PilXcpApp(target)]
    return apps, target, calibration


def _read_all(apps, addr: int, n: int) -> list:
    out = []
    for app in apps:
        buf = bytearray(n + 2)
        ok = app.read(addr, xcp_map.XCP_ADDR_EXT, n, buf, 1)
        out.append((ok, bytes(buf[1 : 1 + n]) if ok else None))
    return out


@pytest.mark.parametrize(("set_name", "calibration_name"), [("roll", "paper"), ("production", "vehicle")])
def test_the_three_forms_answer_every_upload_alike(c_build_dir, set_name, calibration_name):
    apps, target, calibration = _three_forms(c_build_dir, set_name, calibration_name)
    assert apps[0].state.state == 1  # RUN: the state has moved
    for f in fields("ecu_state_t"):
        answers = _read_all(apps, xcp_map.ECU_STATE_ADDR + f.offset, f.size)
        if f.is_pointer:  # an address of the target's: refused by every form
            assert answers == [(False, None)] * len(apps), f.name
            continue
        memory = bytes(target.uc.mem_read(xcp_map.ECU_STATE_ADDR + f.offset, f.size))
        assert answers == [(True, memory)] * len(apps), f.name
    for run in runs("ecu_state_t"):  # whole ranges, their padding included
        for at in range(run.offset, run.offset + run.length, CHUNK):
            n = min(CHUNK, run.offset + run.length - at)
            memory = bytes(target.uc.mem_read(xcp_map.ECU_STATE_ADDR + at, n))
            assert _read_all(apps, xcp_map.ECU_STATE_ADDR + at, n) == [(True, memory)] * len(apps)
    image = bytes(ecu_cal_image(calibration.block))
    for base in (xcp_map.ECU_CAL_REF_ADDR, xcp_map.ECU_CAL_WORK_ADDR):
        for at in range(0, len(image), CHUNK):
            n = min(CHUNK, len(image) - at)
            assert _read_all(apps, base + at, n) == [(True, image[at : at + n])] * len(apps)
    memory = bytes(target.uc.mem_read(xcp_map.ECU_CAL_WORK_ADDR, len(image)))
    assert memory == image  # the working page is at its address on the target
    size = target_size("ecu_state_t")
    for addr, n in (
        (xcp_map.ECU_STATE_ADDR - 1, 2),  # across the start of the state
        (xcp_map.ECU_STATE_ADDR + size - 2, 4),  # across its end
        (xcp_map.ECU_CAL_REF_ADDR + len(image) - 1, 2),
        (xcp_map.ECU_CAL_WORK_ADDR + len(image), 1),
        (0x1000_0000, 4),
    ):
        assert _read_all(apps, addr, n) == [(False, None)] * len(apps), hex(addr)
    for app in apps:
        assert not app.read(xcp_map.ECU_STATE_ADDR + 4, 2, 1, bytearray(1), 0)  # another extension
        assert not app.write(xcp_map.ECU_CAL_WORK_ADDR, xcp_map.XCP_ADDR_EXT_ID, b"x", 0, 1)
    # GET_ID type 1: the A2L file's name, read where the app says
    name = xcp_map.XCP_ID_A2L_NAME.encode()
    assert COMMITTED_A2L.stem == xcp_map.XCP_ID_A2L_NAME
    ids = [app.get_id(xcp_map.XCP_ID_TYPE_A2L_NAME) for app in apps]
    assert ids == [(len(name), 0, xcp_map.XCP_ADDR_EXT_ID)] * len(apps)
    assert [app.get_id(0) for app in apps] == [(0, 0, 0)] * len(apps)
    length, addr, ext = ids[0]
    for app in apps:
        buf = bytearray(length)
        assert app.read(addr, ext, length, buf, 0) == 1 and bytes(buf) == name
        assert app.read(addr + 1, ext, length, buf, 0) == 0  # past its end


def test_pages_and_downloads_alike(c_build_dir):
    apps, target, calibration = _three_forms(c_build_dir, "roll", "paper")
    image = bytes(ecu_cal_image(calibration.block))
    gain = next(f for f in fields(EcuCal.C_TYPE_NAME) if f.name == "skyhook_gain_rel_mn_per_lsb")
    new = (calibration.block.skyhook_gain_rel_mn_per_lsb + 7).to_bytes(4, "little", signed=True)
    seg, ref, work = xcp_map.XCP_CAL_SEGMENT, xcp_map.XCP_CAL_PAGE_REFERENCE, xcp_map.XCP_CAL_PAGE_WORKING
    for app in apps:
        at = xcp_map.ECU_CAL_REF_ADDR + gain.offset
        assert not app.write(at, 0, new, 0, 4)  # the reference page is flash
        assert not app.write(xcp_map.ECU_STATE_ADDR + 4, 0, b"\1", 0, 1)  # the state is read only
        assert app.get_cal_page(seg, XCP_PAGE_MODE_XCP) == ref
        assert app.set_cal_page(seg, work, XCP_PAGE_MODE_XCP) == XCP_ERR_OK
        assert app.write(at, 0, b"..." + new, 3, 4)
        assert app.get_cal_page(seg, XCP_PAGE_MODE_ECU) == ref
        assert app.get_cal_page(seg, XCP_PAGE_MODE_XCP) == work
        assert app.set_cal_page(seg, work, XCP_PAGE_MODE_ECU) == XCP_ERR_OK
        assert app.set_cal_page(1, work, XCP_PAGE_MODE_ECU) == XCP_ERR_SEGMENT_NOT_VALID
        assert app.set_cal_page(9, ref, XCP_PAGE_MODE_XCP | XCP_PAGE_MODE_ALL) == XCP_ERR_OK
        assert app.set_cal_page(seg, 2, XCP_PAGE_MODE_ECU) == XCP_ERR_PAGE_NOT_VALID
        assert app.set_cal_page(seg, work, 0x04) == XCP_ERR_MODE_NOT_VALID
        assert app.get_cal_page(seg, XCP_PAGE_MODE_ECU) == work
        assert app.get_cal_page(seg, XCP_PAGE_MODE_XCP) == ref
        assert app.get_cal_page(seg, XCP_PAGE_MODE_ECU | XCP_PAGE_MODE_XCP) == -1
        assert app.copy_cal_page(seg, work, seg, ref) == XCP_ERR_WRITE_PROTECTED
    want = image[: gain.offset] + new + image[gain.offset + 4 :]
    for base, page in ((xcp_map.ECU_CAL_WORK_ADDR, work), (xcp_map.ECU_CAL_REF_ADDR, ref)):
        expected = want if page == work else image
        for at in range(0, len(image), CHUNK):
            n = min(CHUNK, len(image) - at)
            assert _read_all(apps, base + at, n) == [(True, expected[at : at + n])] * len(apps)
    assert apps[0].ecu_cal_image() == want
    block = block_of_image(want)  # the block the Python ECU would run on: the new gain, a stale CRC
    assert block.skyhook_gain_rel_mn_per_lsb == calibration.block.skyhook_gain_rel_mn_per_lsb + 7
    assert bytes(ecu_cal_image(block)) == want
    assert ecu_cal_check(block) == ECU_INIT_E_CAL_CRC
    lib = apps[1].lib
    cal = lib.xcp_app_ecu_cal(ctypes.byref(apps[1].ctx))
    assert ctypes.string_at(cal, len(image)) == want  # the C app hands the ECU its working page
    assert bytes(target.uc.mem_read(xcp_map.ECU_CAL_WORK_ADDR, len(image))) == want
    for app in apps:
        assert app.copy_cal_page(seg, ref, seg, work) == XCP_ERR_OK
    assert _read_all(apps, xcp_map.ECU_CAL_WORK_ADDR + gain.offset, 4) == [
        (True, image[gain.offset : gain.offset + 4])
    ] * len(apps)


# --- hil a2l ----------------------------------------------------------------------------------


def test_hil_a2l_writes_the_file_and_never_overwrites_anothers(tmp_path, capsys):
    out = tmp_path / "ecu.a2l"
    assert hil_main(["a2l", "--out", str(out)]) == 0
    assert out.read_text() == COMMITTED_A2L.read_text()
    assert hil_main(["a2l", "--out", str(out), "--calibration", "vehicle"]) == 0  # its own file: replaced
    vehicle = load_calibration("vehicle").block
    assert f"cal_id 0x{vehicle.cal_id:08X}" in out.read_text().splitlines()[1]
    other = tmp_path / "notes.a2l"
    other.write_text("mine\n")
    capsys.readouterr()
    assert hil_main(["a2l", "--out", str(other)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not written by hil a2l" in err
    assert other.read_text() == "mine\n"
    assert hil_main(["a2l", "--out", str(tmp_path / "x.a2l"), "--calibration", "nope"]) == 2
    assert not (tmp_path / "x.a2l").exists()
    assert hil_main(["a2l", "--out", str(tmp_path)]) == 2


@pytest.fixture(scope="module")
def forms(c_build_dir):
    return _three_forms(c_build_dir, "roll", "paper")


_REGIONS = (xcp_map.ECU_STATE_ADDR, xcp_map.ECU_CAL_REF_ADDR, xcp_map.ECU_CAL_WORK_ADDR)
_op = st.one_of(
    st.tuples(
        st.just("read"),
        st.sampled_from(_REGIONS),
        st.integers(-8, 3700),
        st.integers(0, 64),
        st.sampled_from((0, 0, 0, 1, 2)),
    ),
    st.tuples(st.just("write"), st.sampled_from(_REGIONS), st.integers(-8, 3700), st.binary(max_size=64)),
    st.tuples(
        st.just("page"), st.integers(0, 2), st.integers(0, 2), st.sampled_from((1, 2, 3, 4, 0x81, 0x82))
    ),
    st.tuples(st.just("copy"), st.integers(0, 1), st.integers(0, 2), st.integers(0, 1), st.integers(0, 2)),
    st.tuples(st.just("id"), st.integers(0, 2)),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=st.lists(_op, max_size=12))
def test_random_accesses_alike(forms, ops):
    """Random streams of uploads, downloads and page calls (hypothesis): every form answers alike."""
    apps, _target, _calibration = forms
    ref, work = xcp_map.XCP_CAL_PAGE_REFERENCE, xcp_map.XCP_CAL_PAGE_WORKING
    for app in apps:  # a known start: reference page for both, the working page the reference's copy
        assert (
            app.set_cal_page(0, ref, XCP_PAGE_MODE_ECU | XCP_PAGE_MODE_XCP | XCP_PAGE_MODE_ALL) == XCP_ERR_OK
        )
        assert app.copy_cal_page(0, ref, 0, work) == XCP_ERR_OK
    for op in ops:
        if op[0] == "read":
            _kind, base, offset, n, ext = op
            answers = []
            for app in apps:
                buf = bytearray(n)
                ok = app.read((base + offset) & 0xFFFFFFFF, ext, n, buf, 0)
                answers.append((ok, bytes(buf) if ok else None))
        elif op[0] == "write":
            _kind, base, offset, data = op
            answers = [app.write((base + offset) & 0xFFFFFFFF, 0, data, 0, len(data)) for app in apps]
        elif op[0] == "page":
            answers = [
                (app.set_cal_page(*op[1:]), app.get_cal_page(op[1], XCP_PAGE_MODE_XCP)) for app in apps
            ]
        elif op[0] == "id":
            answers = [app.get_id(op[1]) for app in apps]
        else:
            answers = [app.copy_cal_page(*op[1:]) for app in apps]
        assert answers.count(answers[0]) == len(answers), (op, answers)
