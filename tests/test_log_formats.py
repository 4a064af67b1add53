"""CAN log formats (hil/logs/asc.py, blf.py, mf4.py, formats.py), ``hil convert`` and ``hil inspect`` on them.

The logs: a real one, written by a short lockstep HIL run (CAN FD with BRS, every frame
received), and the hand-written ``candump_fd_mixed.log`` (remote, error, extended,
classical and ESI frames) with some frames marked as sent (`` T``), also with
nanosecond times. Each is converted to every format and read back with python-can's
own readers, with asammdf directly (MF4), and with ours, frame for frame, at the
format's timestamp precision.
"""

from __future__ import annotations

import itertools
import json
import struct
import subprocess
import sys
import time
import zlib
from dataclasses import dataclass, replace
from pathlib import Path

import can
import pytest
from can.util import channel2int, len2dlc
from conftest import kill_hubs

from hil.cli import main as cli
from hil.logs import formats
from hil.logs.candump import read_candump_log
from hil.logs.frame import NS_PER_S, LogFormatError, LogFrame
from hil.logs.python_can import LogWriteError

FILES = Path(__file__).parent / "files" / "logs"
CANDUMP_FD_MIXED = FILES / "candump_fd_mixed.log"
NS_PER_US = 1000
SENT_IDS = ("101", "200")  # the ECU's frames: marked as sent in the directions log
# added to every time of the nanosecond log: the first frame then lies 234.567891 ms into its
# second, off the millisecond that ASC's and BLF's headers hold, and no time is a whole us or a half
NS_SHIFT = 1_234_567_891

SHORT_RUN = """name = "short"
duration_s = 0.1
speed_kmh = 20.0

[[bump]]
track = "left"
front_axle_arrival_s = 0.02
length_m = 0.40
height_m = 0.075
"""


@dataclass(frozen=True)
class Case:
    """One format and what it keeps (capability flags, as python-can's own round-trip tests)."""

    name: str
    precision_ns: int
    error_details: bool  # an error frame's class bits and data

    @property
    def extension(self) -> str:
        return formats.FORMATS[self.name].extension


CASES = [Case("asc", 1000, False), Case("blf", 1, True), Case("mf4", 1, True)]
IDS = [c.name for c in CASES]


# --- logs ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def run_log(tmp_path_factory) -> Path:
    """The candump log of a 0.1 s lockstep HIL run (plant and ECU processes on a private bus)."""
    from hil.nodes.run import run_hil
    from plant.scenario import load_scenario

    root = tmp_path_factory.mktemp("hil_run")
    (root / "short.toml").write_text(SHORT_RUN)
    bus_dir = root / "bus"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HIL_UDSBUS_DIR", str(bus_dir))
        for var in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_CONFIG"):
            mp.delenv(var, raising=False)
        try:
            run = run_hil(load_scenario(root / "short.toml"), root / "out")
        finally:
            kill_hubs(bus_dir)
    return run.files.log


@pytest.fixture(scope="module")
def directions_log(tmp_path_factory) -> Path:
    """``candump_fd_mixed.log`` with the ECU's frames marked as sent (python-can's `` T``)."""
    lines = []
    for line in CANDUMP_FD_MIXED.read_text().splitlines():
        ident = line.split()[2].split("#")[0]
        lines.append(f"{line} T" if ident in SENT_IDS else line)
    path = tmp_path_factory.mktemp("logs") / "directions.log"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def ns_log(tmp_path_factory, directions_log) -> Path:
    """The directions log ``NS_SHIFT`` ns later: 9-decimal times, a start off the millisecond."""
    path = tmp_path_factory.mktemp("logs") / "nanoseconds.log"
    path.write_text("\n".join(formats.candump_line(replace(f, timestamp_ns=f.timestamp_ns + NS_SHIFT))
                              for f in read_candump_log(directions_log)) + "\n")  # fmt: skip
    return path


def test_the_logs_hold_what_the_formats_must_keep(run_log, directions_log):
    run = read_candump_log(run_log)
    assert len(run) > 200 and all(f.is_fd and f.brs and f.channel == "vcan0" and f.is_rx for f in run)
    mixed = read_candump_log(directions_log)
    assert {f.is_rx for f in mixed} == {True, False}
    assert any(f.is_error and f.arbitration_id and any(f.data) for f in mixed)
    assert any(f.is_remote for f in mixed) and any(f.esi for f in mixed) and any(f.is_extended for f in mixed)
    assert any(not f.is_fd for f in mixed)


# --- comparing frames -----------------------------------------------------------------------


def _expected_us(frame: LogFrame) -> int:
    """The frame's time in whole us, rounded as ASC's 6 decimals round it."""
    return round(frame.timestamp_ns / NS_PER_US)


def assert_same_frames(got: list[LogFrame], want: list[LogFrame], case: Case | None, renamed=True):
    """Frame for frame: everything a frame has, times at the format's precision, channels by number."""
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        where = f"frame {w.line}"
        if case is not None and case.precision_ns == NS_PER_US:
            assert g.timestamp_ns == _expected_us(w) * NS_PER_US, where
        else:
            assert g.timestamp_ns == w.timestamp_ns, where
        if renamed:
            assert g.channel == f"can{channel2int(w.channel)}", where
        else:
            assert g.channel == w.channel, where
        if w.is_error and case is not None and not case.error_details:
            assert (g.is_error, g.arbitration_id, g.data) == (True, 0, b""), where  # ASC: time and channel
            continue
        fields = (
            "arbitration_id",
            "is_extended",
            "is_fd",
            "brs",
            "esi",
            "is_remote",
            "is_error",
            "dlc",
            "data",
        )
        assert [getattr(g, f) for f in fields] == [getattr(w, f) for f in fields], where
        if not w.is_error:  # python-can's writers give an error frame no direction
            assert g.is_rx == w.is_rx, where


def assert_python_can_messages(msgs: list[can.Message], want: list[LogFrame], case: Case):
    """python-can's reader: its float epoch times hold 0.24 us, so they are compared in whole us."""
    assert len(msgs) == len(want)
    for m, w in zip(msgs, want, strict=True):
        where = f"frame {w.line}"
        assert round(m.timestamp * 1e6) == _expected_us(w), where
        assert m.channel == channel2int(w.channel), where
        assert m.is_error_frame == w.is_error, where
        if w.is_error:
            if case.error_details:
                assert (m.arbitration_id, bytes(m.data)) == (w.arbitration_id, w.data), where
            continue
        assert (m.arbitration_id, m.is_extended_id, m.is_remote_frame) == (
            w.arbitration_id,
            w.is_extended,
            w.is_remote,
        ), where
        assert (m.is_fd, m.bitrate_switch, m.error_state_indicator) == (w.is_fd, w.brs, w.esi), where
        assert m.is_rx == w.is_rx, where
        if w.is_remote:
            assert m.dlc == w.dlc, where
        else:
            assert bytes(m.data) == w.data, where


def _convert(src: Path, case: Case, tmp_path: Path) -> Path:
    out = tmp_path / f"{src.stem}{case.extension}"
    result = formats.convert(src, case.name, out)
    assert result.frames == len(read_candump_log(src)) and out.is_file()
    return out


# --- python-can reads what we write, and we read it back ----------------------------------


@pytest.mark.parametrize("case", CASES, ids=IDS)
@pytest.mark.parametrize("log", ["run_log", "directions_log"])
def test_python_can_and_we_read_back_every_frame(case, log, request, tmp_path):
    src = request.getfixturevalue(log)
    want = read_candump_log(src)
    out = _convert(src, case, tmp_path)
    options = {"relative_timestamp": False} if case.name == "asc" else {}
    with can.LogReader(str(out), **options) as reader:
        msgs = list(reader)
    if case.name == "mf4":  # MF4Reader merges its groups by time: the order of equal times may differ
        msgs.sort(key=lambda m: m.timestamp)
    assert_python_can_messages(msgs, want, case)
    assert_same_frames(formats.read_frames(out), want, case)


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_nanoseconds_kept_where_the_format_keeps_them(case, ns_log, tmp_path):
    want = read_candump_log(ns_log)
    assert all(f.timestamp_ns % NS_PER_US == NS_SHIFT % NS_PER_US for f in want)
    got = formats.read_frames(_convert(ns_log, case, tmp_path))
    assert_same_frames(got, want, case)  # BLF, MF4: the ns; ASC: rounded to the us


def test_mf4_read_with_asammdf_directly(directions_log, tmp_path):
    import asammdf

    want = read_candump_log(directions_log)
    out = _convert(directions_log, Case("mf4", 1, True), tmp_path)
    mdf = asammdf.MDF(str(out))
    try:
        start_ns = mdf.header.abs_time
        assert start_ns == want[0].timestamp_ns  # the header starts at the log's first frame
        groups = {
            name: mdf.get(name, i, raw=True)
            for i, group in enumerate(mdf.groups)
            for name in ("CAN_DataFrame", "CAN_ErrorFrame", "CAN_RemoteFrame")
            if name in {c.name for c in group.channels}
        }
    finally:
        mdf.close()
    data = groups["CAN_DataFrame"]
    frames = [f for f in want if not f.is_error and not f.is_remote]
    s = data.samples
    assert len(s) == len(frames)
    for i, f in enumerate(frames):
        assert start_ns + round(float(data.timestamps[i]) * NS_PER_S) == f.timestamp_ns
        assert int(s["CAN_DataFrame.ID"][i]) == f.arbitration_id
        assert int(s["CAN_DataFrame.IDE"][i]) == f.is_extended
        assert int(s["CAN_DataFrame.EDL"][i]) == f.is_fd
        assert int(s["CAN_DataFrame.BRS"][i]) == f.brs
        assert int(s["CAN_DataFrame.ESI"][i]) == f.esi
        assert int(s["CAN_DataFrame.Dir"][i]) == (0 if f.is_rx else 1)  # 0 Rx, 1 Tx
        assert int(s["CAN_DataFrame.BusChannel"][i]) == channel2int(f.channel)
        assert int(s["CAN_DataFrame.DLC"][i]) == (len2dlc(len(f.data)) if f.is_fd else len(f.data))
        length = int(s["CAN_DataFrame.DataLength"][i])
        assert s["CAN_DataFrame.DataBytes"][i][:length].tobytes() == f.data
    (error,) = [f for f in want if f.is_error]
    e = groups["CAN_ErrorFrame"].samples
    assert int(e["CAN_ErrorFrame.ID"][0]) == error.arbitration_id
    assert e["CAN_ErrorFrame.DataBytes"][0][: int(e["CAN_ErrorFrame.DataLength"][0])].tobytes() == error.data
    (remote,) = [f for f in want if f.is_remote]
    r = groups["CAN_RemoteFrame"].samples
    assert (int(r["CAN_RemoteFrame.ID"][0]), int(r["CAN_RemoteFrame.DLC"][0])) == (remote.arbitration_id, 0)


# --- round trips ----------------------------------------------------------------------------


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_round_trip_candump_to_format_to_candump(case, directions_log, tmp_path):
    out = _convert(directions_log, case, tmp_path)
    back = tmp_path / "back.log"
    assert formats.convert(out, "candump", back).frames == len(read_candump_log(directions_log))
    assert_same_frames(read_candump_log(back), read_candump_log(directions_log), case)
    if case.error_details:  # channel can0 stays can0: the very same file
        assert back.read_bytes() == directions_log.read_bytes()


def test_round_trip_of_the_run_log_through_every_format(run_log, tmp_path):
    """candump -> ASC -> BLF -> MF4 -> candump: the run's log, its channel renamed vcan0 -> can0."""
    path = run_log
    for name in ("asc", "blf", "mf4", "candump"):
        nxt = tmp_path / f"step_{name}{formats.FORMATS[name].extension}"
        formats.convert(path, name, nxt)
        path = nxt
    assert path.read_text() == run_log.read_text().replace(" vcan0 ", " can0 ")


def test_write_formats_writes_beside_the_log(run_log, tmp_path):
    log = tmp_path / "can.log"
    log.write_bytes(run_log.read_bytes())
    paths = formats.write_formats(log, ["asc", "blf", "mf4"], tmp_path)
    assert paths == [tmp_path / "can.asc", tmp_path / "can.blf", tmp_path / "can.mf4"]
    want = read_candump_log(log)
    for path, case in zip(paths, CASES, strict=True):
        assert_same_frames(formats.read_frames(path), want, case)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["can.asc", "can.blf", "can.log", "can.mf4"]


# --- hil inspect ----------------------------------------------------------------------------


def _inspect_json(log: Path, tmp_path: Path, capsys, *extra) -> dict:
    out = tmp_path / f"{log.name}.json"
    assert cli.main(["inspect", str(log), "--json", str(out), *extra]) == 0
    capsys.readouterr()
    stats = json.loads(out.read_text())
    assert stats.pop("log") == str(log)
    return stats


@pytest.mark.parametrize("case", CASES, ids=IDS)
@pytest.mark.parametrize("log", ["run_log", "directions_log"])
def test_inspect_gives_the_same_statistics_on_every_format(case, log, request, tmp_path, capsys):
    src = request.getfixturevalue(log)
    want = _inspect_json(src, tmp_path, capsys)
    got = _inspect_json(_convert(src, case, tmp_path), tmp_path, capsys)
    assert got.pop("channel") == f"can{channel2int(want.pop('channel'))}"
    if not case.error_details and want["error_frames"]:
        assert want.pop("error_classes") != 0 and got.pop("error_classes") == 0  # ASC: details lost
    assert got == want
    assert want["frames"] > 0 and any(m["e2e"] for m in want["messages"])


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_inspect_csv_the_same_on_every_format(case, run_log, tmp_path, capsys):
    rows = {}
    for path in (run_log, _convert(run_log, case, tmp_path)):
        out = tmp_path / f"{path.name}.csv"
        assert cli.main(["inspect", str(path), "--csv", str(out)]) == 0
        rows[path.suffix] = out.read_text().replace(",vcan0,", ",can0,")
    assert rows[".log"] == rows[case.extension] and rows[".log"].count("\n") > 200
    capsys.readouterr()


def test_inspect_sniffs_binary_formats_of_another_extension(directions_log, tmp_path, capsys):
    blf = _convert(directions_log, Case("blf", 1, True), tmp_path)
    mf4 = _convert(directions_log, Case("mf4", 1, True), tmp_path)
    want = _inspect_json(blf, tmp_path, capsys)
    for path in (blf, mf4):
        odd = path.with_suffix(".bin")
        odd.write_bytes(path.read_bytes())
        assert formats.format_of(odd, default="candump").name == path.suffix[1:]
        got = _inspect_json(odd, tmp_path, capsys)
        assert got == want
    with pytest.raises(formats.UnknownLogFormatError, match="unknown log file extension"):
        formats.format_of(tmp_path / "x.bin")


# --- bad input ------------------------------------------------------------------------------


def _one_line_error(capsys, argv) -> str:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_truncated_blf_is_one_line_error(directions_log, tmp_path, capsys):
    blf = _convert(directions_log, Case("blf", 1, True), tmp_path)
    cut = tmp_path / "cut.blf"
    cut.write_bytes(blf.read_bytes()[:-100])
    assert "truncated: its header gives" in _one_line_error(capsys, ["inspect", str(cut)])
    assert "truncated" in _one_line_error(
        capsys, ["convert", str(cut), "--to", "asc", "--out", str(tmp_path / "a.asc")]
    )
    assert not (tmp_path / "a.asc").exists()
    head = tmp_path / "head.blf"
    head.write_bytes(blf.read_bytes()[:40])
    assert "truncated BLF: 40 bytes" in _one_line_error(capsys, ["inspect", str(head)])


BLF_HEADER_SIZE = 144
OBJ_SIZE_OFFSET = 8  # in an object's base header: "LOBJ", header size, version, object size, type


@pytest.fixture()
def small_containers(monkeypatch):
    """python-can's BLF writer makes containers of 1 kB of frames: a small log spans several."""
    monkeypatch.setattr(can.BLFWriter, "max_container_size", 1024)


def _blf(src: Path, tmp_path: Path) -> bytes:
    blf = _convert(src, Case("blf", 1, True), tmp_path)
    data = blf.read_bytes()
    assert data.count(b"LOBJ") > 2  # several containers
    return data


def _with_object_size(data: bytes, offset: int, size: int) -> bytes:
    out = bytearray(data)
    assert out[offset : offset + 4] == b"LOBJ"
    out[offset + OBJ_SIZE_OFFSET : offset + OBJ_SIZE_OFFSET + 4] = struct.pack("<L", size)
    return bytes(out)


def _with_first_frame_size(data: bytes, size: int) -> bytes:
    """The BLF ``data`` with the first frame of its first container claiming ``size`` bytes."""
    base, container = 16, 16
    (obj_size,) = struct.unpack_from("<L", data, BLF_HEADER_SIZE + OBJ_SIZE_OFFSET)
    method, stated = struct.unpack_from("<H6xL4x", data, BLF_HEADER_SIZE + base)
    assert method == 2  # zlib
    frames = _with_object_size(
        zlib.decompress(data[BLF_HEADER_SIZE + base + container : BLF_HEADER_SIZE + obj_size]), 0, size
    )
    packed = zlib.compress(frames)
    new_size = base + container + len(packed)
    obj = (
        struct.pack("<4sHHLL", b"LOBJ", base, 1, new_size, 10)
        + struct.pack("<H6xL4x", method, stated)
        + packed
        + bytes(new_size % 4)
    )
    out = bytearray(data[:BLF_HEADER_SIZE] + obj + data[BLF_HEADER_SIZE + obj_size + obj_size % 4 :])
    out[16:24] = struct.pack("<Q", len(out))  # the header's file size
    return bytes(out)


@pytest.mark.parametrize(
    ("damage", "reason"),
    [
        # python-can's reader took the first container's frames and called the file whole
        (
            lambda d: _with_object_size(d, BLF_HEADER_SIZE, 0xFFFFFFF0),
            "offset 144: it claims 4294967280 bytes, past the end",
        ),
        (lambda d: _with_object_size(d, BLF_HEADER_SIZE, 0), "offset 144: it claims 0 bytes, less than"),
        (lambda d: d[:4] + struct.pack("<L", 100) + d[8:], "a header of 100 bytes"),
        (lambda d: d[:100], "truncated BLF: 100 bytes, shorter than the 144-byte file header"),
        (lambda d: d + bytes(40), "unread bytes from offset"),
        (lambda d: d[:16] + struct.pack("<Q", len(d) + 10) + d[24:] + bytes(10), "10 stray bytes at offset"),
        (
            lambda d: d[:32] + struct.pack("<L", struct.unpack_from("<L", d, 32)[0] + 1) + d[36:],
            "header gives",
        ),
    ],
    ids=["size-past-end", "size-0", "header-100", "file-100", "bytes-after", "stray-bytes", "object-count"],
)
def test_damaged_blf_is_one_line_error_naming_the_offset(
    small_containers, directions_log, tmp_path, capsys, damage, reason
):
    bad = tmp_path / "bad.blf"
    bad.write_bytes(damage(_blf(directions_log, tmp_path)))
    assert reason in _one_line_error(capsys, ["inspect", str(bad)])
    out = tmp_path / "out.asc"
    assert reason in _one_line_error(capsys, ["convert", str(bad), "--to", "asc", "--out", str(out)])
    assert not out.exists()


def test_blf_frame_of_size_0_is_an_error_not_the_same_frame_forever(
    small_containers, directions_log, tmp_path
):
    bad = tmp_path / "bad.blf"
    bad.write_bytes(_with_first_frame_size(_blf(directions_log, tmp_path), 0))
    n = len(read_candump_log(directions_log))
    with pytest.raises(
        LogFormatError,
        match="container at offset 144, byte 0 of its data: an object of type .* claims 0 bytes",
    ):
        list(itertools.islice(formats.iter_frames(bad), n + 1))  # python-can's reader never ended


def test_replay_of_a_damaged_blf_fails(small_containers, run_log, tmp_path, capsys):
    data = _blf(run_log, tmp_path)
    bad = tmp_path / "bad.blf"
    bad.write_bytes(_with_object_size(data, BLF_HEADER_SIZE, 0xFFFFFFF0))
    assert cli.main(["replay", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "past the end of the file" in err, err


MDF_DZ_DATA = 48  # a DZ block: its 24-byte header, 24 bytes of fields, then the zlib data


def test_mf4_whose_compressed_data_is_damaged_is_one_line_error(directions_log, tmp_path):
    mf4 = bytearray(_convert(directions_log, Case("mf4", 1, True), tmp_path).read_bytes())
    dz = mf4.find(b"##DZ")
    assert dz > 0  # python-can's writer compresses the records
    mf4[dz + MDF_DZ_DATA + 20] ^= 0xFF
    bad = tmp_path / "bad.mf4"
    bad.write_bytes(mf4)
    with pytest.raises(LogFormatError, match="damaged MF4: the records of group"):
        formats.read_frames(bad)
    # asammdf logs a traceback of the data it cannot decompress: not on hil's stderr
    proc = subprocess.run(
        [sys.executable, "-m", "hil", "inspect", str(bad), "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and proc.stdout == "", proc.stdout
    assert proc.stderr.startswith("hil inspect: error: ") and proc.stderr.count("\n") == 1, proc.stderr
    assert "damaged MF4" in proc.stderr and "Traceback" not in proc.stderr


def test_garbage_mf4_and_asc_are_one_line_errors(tmp_path, capsys):
    garbage = bytes(range(256)) * 8
    mf4 = tmp_path / "garbage.mf4"
    mf4.write_bytes(garbage)
    assert "not an MDF file" in _one_line_error(capsys, ["inspect", str(mf4)])
    asc = tmp_path / "garbage.asc"
    asc.write_bytes(garbage)
    assert "not an ASC text file" in _one_line_error(capsys, ["inspect", str(asc)])
    text = tmp_path / "text.asc"
    text.write_text("hello\nworld\n")
    assert "no CAN frames" in _one_line_error(capsys, ["inspect", str(text)])


def test_unknown_extension_and_bad_outputs(directions_log, tmp_path, capsys):
    odd = tmp_path / "log.xyz"
    odd.write_bytes(directions_log.read_bytes())
    err = _one_line_error(capsys, ["convert", str(odd), "--to", "blf", "--out", str(tmp_path / "o.blf")])
    assert "unknown log file extension '.xyz'" in err and not (tmp_path / "o.blf").exists()
    err = _one_line_error(
        capsys, ["convert", str(directions_log), "--to", "blf", "--out", str(tmp_path / "o.xyz")]
    )
    assert "ends in .blf" in err
    # the input is never overwritten, and a format of another extension is refused
    err = _one_line_error(
        capsys, ["convert", str(directions_log), "--to", "candump", "--out", str(directions_log)]
    )
    assert "is the input log" in err
    with pytest.raises(formats.UnknownLogFormatError, match="unknown log file extension '.xyz'"):
        formats.read_frames(odd)
    with pytest.raises(formats.UnknownLogFormatError, match="unknown log format"):
        formats.convert(directions_log, "trc", tmp_path / "o.trc")
    # hil inspect reads an unknown extension as candump: garbage there is candump's one-line error
    odd.write_bytes(b"\x00garbage\n")
    assert "not a candump -L line" in _one_line_error(capsys, ["inspect", str(odd)])


def test_bad_input_from_the_command_line_exits_2_in_one_line(tmp_path):
    mf4 = tmp_path / "garbage.mf4"
    mf4.write_bytes(b"MDF     4.10" + bytes(200))
    out = tmp_path / "o.asc"
    proc = subprocess.run(
        [sys.executable, "-m", "hil", "convert", str(mf4), "--to", "asc", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("hil convert: error: ") and proc.stderr.count("\n") == 1, proc.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == [mf4]


def test_failed_conversion_leaves_the_old_file_and_no_temporary(directions_log, tmp_path):
    unnumbered = tmp_path / "unnumbered.log"
    unnumbered.write_text(directions_log.read_text().replace(" can0 ", " vcan "))
    out = tmp_path / "o.blf"
    out.write_bytes(b"old")
    with pytest.raises(LogWriteError, match="'vcan'.*does not end in a number"):
        formats.convert(unnumbered, "blf", out)
    assert out.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.blf", "unnumbered.log"]


def test_two_names_of_one_channel_number_are_refused(directions_log, tmp_path):
    lines = directions_log.read_text().splitlines()
    lines[5] = lines[5].replace(" can0 ", " vcan0 ")
    two = tmp_path / "two.log"
    two.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogWriteError, match="'can0' and 'vcan0' would both be channel 0"):
        formats.convert(two, "mf4", tmp_path / "o.mf4")


def test_frames_out_of_order_are_refused_by_our_readers(directions_log, tmp_path):
    """A time going backwards on a channel: the candump reader's rule, for every format."""
    frames = read_candump_log(directions_log)
    swapped = [frames[0], frames[2], frames[1], *frames[3:]]
    for case in CASES:
        out = tmp_path / f"swapped{case.extension}"
        formats.FORMATS[case.name].write(iter(swapped), out)
        with pytest.raises(LogFormatError, match="earlier than the previous frame of channel can0"):
            formats.read_frames(out)


def test_convert_command_prints_notes_of_what_the_format_drops(run_log, directions_log, tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "hil",
            "convert",
            str(directions_log),
            "--to",
            "asc",
            "--out",
            str(tmp_path / "d.asc"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == f"{tmp_path / 'd.asc'}: {len(read_candump_log(directions_log))} frames, asc\n"
    assert "1 error frame(s): ASC keeps their time and channel" in proc.stderr
    result = formats.convert(run_log, "blf", tmp_path / "r.blf")
    assert result.notes == ["channel vcan0 is stored as a number and reads back as can0"]


def test_asc_line_cut_off_is_an_error_not_a_shorter_frame(directions_log, tmp_path, capsys):
    asc = _convert(directions_log, Case("asc", 1000, False), tmp_path)
    lines = asc.read_text().splitlines()
    i = next(n for n, line in enumerate(lines) if " 6F1 " in line)
    lines[i] = lines[i][: lines[i].index(" d 8 ") + len(" d 8 02 01")]  # 2 of its 8 bytes
    cut = tmp_path / "cut.asc"
    cut.write_text("\n".join(lines) + "\n")
    assert "has 2 data bytes for a length of 8" in _one_line_error(capsys, ["inspect", str(cut)])


def test_mf4_carries_the_database_given(directions_log, tmp_path, capsys):
    import asammdf

    from hil.bus.dbc import DBC_PATH

    out = tmp_path / "with_dbc.mf4"
    argv = ["convert", str(directions_log), "--to", "mf4", "--out", str(out), "--dbc", str(DBC_PATH)]
    assert cli.main(argv) == 0
    mdf = asammdf.MDF(str(out))
    try:
        data, name, _ = mdf.extract_attachment(0)
    finally:
        mdf.close()
    assert bytes(data) == DBC_PATH.read_bytes() and Path(name).name == DBC_PATH.name
    bad = ["convert", str(directions_log), "--to", "blf", "--out", str(tmp_path / "o.blf"), "--dbc", "x.dbc"]
    assert "--dbc attaches a database to an MF4 file" in _one_line_error(capsys, bad)


def test_candump_writer_keeps_remote_dlc_and_nanoseconds(tmp_path):
    log = tmp_path / "r.log"
    log.write_text("(0000000001.000000001) can0 123#R8\n(0000000001.000002) can1 456#0102 T\n")
    frames = read_candump_log(log)
    assert [formats.candump_line(f) for f in frames] == log.read_text().splitlines()
    blf = tmp_path / "r.blf"
    formats.convert(log, "blf", blf)  # a log from time 0 (before BLF's header dates): offsets from 0
    assert_same_frames(formats.read_frames(blf), frames, Case("blf", 1, True))


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_format_table_states_each_module_precision(case):
    import importlib

    fmt = formats.FORMATS[case.name]
    assert fmt.precision_ns == case.precision_ns
    assert importlib.import_module(fmt.module).TIMESTAMP_PRECISION_NS == case.precision_ns
    assert formats.format_of(f"x{case.extension.upper()}") is fmt


@pytest.fixture(params=["UTC", "America/New_York"])
def time_zone(request, monkeypatch):
    """This process in the time zone ``request.param`` (python-can writes ASC and MF4 in local time)."""
    monkeypatch.setenv("TZ", request.param)
    time.tzset()
    yield request.param
    monkeypatch.undo()
    time.tzset()


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_we_read_what_python_cans_own_writers_write(case, ns_log, tmp_path, time_zone):
    """Files of plain ``can.Logger`` (its own starts and float epoch times) read with our readers.

    python-can stores float epoch times (about 0.24 us): BLF and MF4 come back within
    1 us; ASC's header start is the first frame cut to the millisecond, so its absolute
    times move by up to 1 ms while every interval stays to the microsecond.
    """
    from hil.logs.python_can import ChannelNumbers, frame_to_message

    want = read_candump_log(ns_log)
    channels = ChannelNumbers()
    path = tmp_path / f"plain{case.extension}"
    with can.Logger(str(path)) as writer:
        for f in want:
            msg = frame_to_message(f, 0, channels)  # times as epoch seconds, as python-can's users give them
            writer.on_message_received(msg)
    got = formats.read_frames(path)
    if case.name == "asc":
        shift = got[0].timestamp_ns - want[0].timestamp_ns
        assert -1_000_000 < shift <= 0
        got = [replace(g, timestamp_ns=g.timestamp_ns - shift) for g in got]
    for g, w in zip(got, want, strict=True):
        assert abs(g.timestamp_ns - w.timestamp_ns) < NS_PER_US, f"frame {w.line}"
    exact = [replace(g, timestamp_ns=w.timestamp_ns) for g, w in zip(got, want, strict=True)]
    assert_same_frames(exact, want, replace(case, precision_ns=1))  # times checked above
