"""What the output writer does with each kind of thing at an output path (hil/files.py)."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from hil import files
from hil.files import OutputFileError, write_atomic, write_atomic_with, write_bytes_atomic

LOG = Path(__file__).parent / "files" / "logs"


def _reader(fifo: Path) -> tuple[threading.Thread, list[bytes]]:
    got: list[bytes] = []

    def read():
        with open(fifo, "rb") as f:
            got.append(f.read())

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    return thread, got


def test_a_new_file_is_created_with_the_umask_mode(tmp_path):
    target = tmp_path / "new.json"
    write_atomic(target, "{}\n")
    assert target.read_text() == "{}\n"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask
    assert [p.name for p in tmp_path.iterdir()] == ["new.json"]  # no temporary file left


def test_a_regular_file_is_replaced_whole_and_keeps_its_mode(tmp_path):
    target = tmp_path / "old.json"
    target.write_text("old contents, longer than the new\n")
    target.chmod(0o600)
    inode = target.stat().st_ino
    write_bytes_atomic(target, b"new\n")
    assert target.read_bytes() == b"new\n"
    assert target.stat().st_ino != inode  # renamed over, not truncated in place
    assert stat.S_IMODE(target.stat().st_mode) == 0o600


def test_a_fifo_is_written_through_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "report.json"
    os.mkfifo(fifo)
    thread, got = _reader(fifo)
    write_atomic(fifo, "through the pipe\n")
    thread.join(timeout=30)
    assert got == [b"through the pipe\n"]
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["report.json"]


def test_a_fifo_without_a_reader_fails_instead_of_hanging(tmp_path, monkeypatch):
    monkeypatch.setattr(files, "FIFO_READER_WAIT_S", 0.0)
    fifo = tmp_path / "nobody.json"
    os.mkfifo(fifo)
    with pytest.raises(OutputFileError, match="no process reads"):
        write_atomic(fifo, "lost\n")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_a_writer_with_a_path_of_its_own_writes_through_a_fifo(tmp_path):
    fifo = tmp_path / "out.log"
    os.mkfifo(fifo)
    thread, got = _reader(fifo)
    write_atomic_with(fifo, lambda tmp: Path(tmp).write_bytes(b"x" * 3_000_000))
    thread.join(timeout=30)
    assert got == [b"x" * 3_000_000]
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def _device_stat(path: str) -> tuple[int, int]:
    st = os.lstat(path)
    return stat.S_IFMT(st.st_mode), st.st_rdev


@pytest.mark.skipif(os.geteuid() != 0, reason="making a character device needs root")
def test_a_private_character_device_stays_a_device(tmp_path):
    null = tmp_path / "null"
    os.mknod(null, stat.S_IFCHR | 0o666, os.makedev(1, 3))  # the null device, ours alone
    before = _device_stat(str(null))
    write_atomic(null, "discarded\n")
    write_atomic_with(null, lambda tmp: Path(tmp).write_text("discarded too\n"))
    assert _device_stat(str(null)) == before
    assert stat.S_ISCHR(before[0])


@pytest.mark.skipif(os.geteuid() == 0, reason="root could replace the machine's /dev/null if this failed")
def test_dev_null_is_written_through(tmp_path):
    before = _device_stat(os.devnull)
    write_atomic(Path(os.devnull), "discarded\n")
    assert _device_stat(os.devnull) == before


def test_a_symlink_is_followed_and_its_regular_target_replaced(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("old\n")
    link = tmp_path / "link.json"
    link.symlink_to(target.name)
    write_atomic(link, "new\n")
    assert link.is_symlink() and os.readlink(link) == "real.json"
    assert target.read_text() == "new\n"


def test_a_dangling_symlink_gets_its_target_created(tmp_path):
    link = tmp_path / "link.json"
    link.symlink_to("made.json")
    write_atomic(link, "made\n")
    assert link.is_symlink()
    assert (tmp_path / "made.json").read_text() == "made\n"


def test_a_symlink_to_a_fifo_writes_through_it(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    link = tmp_path / "link.json"
    link.symlink_to(fifo)
    thread, got = _reader(fifo)
    write_atomic(link, "via the link\n")
    thread.join(timeout=30)
    assert got == [b"via the link\n"]
    assert link.is_symlink() and stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_a_directory_is_refused_and_left_alone(tmp_path):
    target = tmp_path / "dir.json"
    target.mkdir()
    (target / "inside").write_text("kept\n")
    with pytest.raises(IsADirectoryError):
        write_atomic(target, "x\n")
    assert (target / "inside").read_text() == "kept\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.json"]


def test_a_missing_directory_names_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such directory"):
        write_atomic(tmp_path / "nowhere" / "x.json", "x\n")


def _hil(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hil", *argv], capture_output=True, text=True, timeout=120, check=False
    )


def _a_log() -> Path:
    return next(p for p in sorted(LOG.iterdir()) if p.suffix == ".log")


def test_hil_inspect_json_into_a_fifo_keeps_the_fifo(tmp_path):
    fifo = tmp_path / "report.json"
    os.mkfifo(fifo)
    thread, got = _reader(fifo)
    result = _hil("inspect", str(_a_log()), "--json", str(fifo))
    thread.join(timeout=60)
    assert result.returncode in (0, 3), result.stderr
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert got and got[0].startswith(b"{")


def test_hil_inspect_json_onto_a_directory_is_one_line(tmp_path):
    result = _hil("inspect", str(_a_log()), "--json", str(tmp_path))
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [f"hil inspect: error: {tmp_path}: Is a directory"]


@pytest.mark.skipif(os.geteuid() != 0, reason="making a character device needs root")
def test_hil_inspect_json_onto_a_character_device_keeps_the_device(tmp_path):
    null = tmp_path / "null"
    os.mknod(null, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    before = _device_stat(str(null))
    result = _hil("inspect", str(_a_log()), "--json", str(null))
    assert result.returncode in (0, 3), result.stderr
    assert _device_stat(str(null)) == before and stat.S_ISCHR(before[0])
    assert _device_stat(os.devnull)[0] == stat.S_IFCHR  # and the machine's own is untouched


def test_a_fifo_whose_reader_goes_away_is_an_error_not_a_broken_pipe(tmp_path):
    fifo = tmp_path / "short.json"
    os.mkfifo(fifo)

    def read_one_byte():
        with open(fifo, "rb") as f:
            f.read(1)

    thread = threading.Thread(target=read_one_byte, daemon=True)
    thread.start()
    with pytest.raises(OutputFileError, match="reader went away") as raised:
        write_bytes_atomic(fifo, b"x" * 8_000_000)  # far more than a pipe buffer holds
    assert not isinstance(raised.value, BrokenPipeError)  # hil's main takes that for its stdout
    thread.join(timeout=30)
