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
