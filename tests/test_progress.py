"""The progress bar draws on a terminal only, and its lines reach stdout either way."""

from __future__ import annotations

import io
import sys

from hil.progress import Progress


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_no_bar_off_a_terminal_and_lines_printed_plainly(monkeypatch, capsys):
    with Progress(3, "job") as bar:
        assert not bar.drawing
        bar.update()
        bar.write("result line")
    captured = capsys.readouterr()
    assert captured.out == "result line\n" and captured.err == ""


def test_a_bar_with_the_time_left_on_a_terminal_unless_quiet(monkeypatch):
    tty = _Tty()
    monkeypatch.setattr(sys, "stderr", tty)
    monkeypatch.setenv("COLUMNS", "100")
    with Progress(4, "hil sim roll") as bar:
        assert bar.drawing
        bar.update(2)
        bar.bar.refresh()
    text = tty.getvalue()
    assert "hil sim roll:  50%" in text and "2/4 steps" in text and "left]" in text
    quiet = _Tty()
    monkeypatch.setattr(sys, "stderr", quiet)
    with Progress(4, "x", quiet=True) as bar:
        bar.update(4)
    assert not bar.drawing and quiet.getvalue() == ""


def test_the_log_tools_count_frames_for_their_bar(tmp_path):
    """hil inspect and hil convert size their bar by the log's frames, in every format."""
    from hil.logs import formats
    from hil.logs.candump import read_candump_log

    log = "tests/files/logs/candump_fd_mixed.log"
    n = len(read_candump_log(log))
    with open(log, "rb") as f:
        assert formats.frame_count_estimate(log) == f.read().count(b"\n")
    for fmt in ("blf", "mf4"):
        out = tmp_path / f"x.{fmt}"
        formats.convert(log, fmt, out)
        assert formats.frame_count_estimate(out) == n, fmt
    assert formats.frame_count_estimate(tmp_path / "missing.blf") is None
    seen = []
    assert len(list(formats.counted(iter(range(2500)), seen.append, every=1000))) == 2500
    assert seen == [1000, 1000, 500]
    got = []
    formats.convert(log, "asc", tmp_path / "x.asc", progress=got.append)
    assert sum(got) == n


def test_hil_inspect_draws_its_bar_on_a_terminal(monkeypatch, capsys):
    from hil.cli.main import main

    tty = _Tty()
    monkeypatch.setattr(sys, "stderr", tty)
    monkeypatch.setenv("COLUMNS", "100")
    assert main(["inspect", "tests/files/logs/candump_fd_mixed.log"]) == 0
    assert "hil inspect:" in tty.getvalue() and "frames" in tty.getvalue()
    quiet = _Tty()
    monkeypatch.setattr(sys, "stderr", quiet)
    assert main(["inspect", "tests/files/logs/candump_fd_mixed.log", "--quiet"]) == 0
    assert quiet.getvalue() == ""
