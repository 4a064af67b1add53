"""hil sim draws a scenario's figures in a forked copy beside its sensitivity runs
(:mod:`hil.pipeline.beside`): what it writes is what one process writes, byte for byte, and the
copy hands back its result, its exception or its death, and never the parent's output again."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import hil.pipeline.sim
from hil.analysis.sensitivity import VARIANTS
from hil.pipeline.beside import FORKS, Beside, BesideError
from hil.pipeline.sim import SimOptions, run_sim
from hil.sim import compiled

SHORT_SCENARIO = Path(__file__).parent / "files" / "scenarios" / "short_1s.toml"

forks = pytest.mark.skipif(not FORKS, reason="this platform runs the call in-process")


def _files(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())}


@forks
def test_the_forked_figures_and_the_run_are_those_of_one_process(tmp_path, monkeypatch):
    out = tmp_path / "out"  # the same directory for both: the command line is in the files
    options = SimOptions(quiet=True)
    forked = run_sim([str(SHORT_SCENARIO)], out, "a command", options)
    forked_files = _files(out)
    for p in out.iterdir():
        p.unlink()
    monkeypatch.setattr(hil.pipeline.sim, "FORKS", False)
    alone = run_sim([str(SHORT_SCENARIO)], out, "a command", options)
    assert forked == alone
    assert sorted(forked_files) == sorted(
        ["summary.json", "report.md", *forked["scenarios"]["short"]["figures"]]
    )
    assert forked_files == _files(out)  # the PNGs too, byte for byte


def test_hil_sims_runs_and_sensitivity_rows_are_on_the_compiled_loop(tmp_path, monkeypatch):
    """Every car of the paper model's run and of each sensitivity variant (the paper's modified
    skyhook, ideal sensing) is one the compiled loop runs: the Python loop is never called."""

    def refused(*args, **kwargs):
        raise AssertionError(f"run_mil called for {args[1]!r}")

    monkeypatch.setattr(compiled, "run_mil", refused)
    options = SimOptions(figures=False, quiet=True)
    summary = run_sim([str(SHORT_SCENARIO)], tmp_path, "a command", options)
    assert set(summary["scenarios"]["short"]["sensitivity"]) == set(VARIANTS)


def _double(x):
    return 2 * x


def _fail():
    raise KeyError("no such thing")


def _die():
    os.kill(os.getpid(), signal.SIGKILL)


def _unpicklable_failure():
    raise ValueError(lambda: None)  # a lambda: its exception cannot be pickled back


@pytest.mark.parametrize("fork", [True, False] if FORKS else [False])
def test_the_result_and_the_exception_come_back(fork):
    with Beside(_double, 21, fork=fork) as call:
        assert call.forked == fork
        assert call.result() == 42
    with Beside(_fail, fork=fork) as call, pytest.raises(KeyError, match="no such thing"):
        call.result()


@forks
def test_a_copy_that_dies_or_cannot_send_its_exception_is_an_error():
    with Beside(_die) as call, pytest.raises(BesideError, match="killed by signal 9"):
        call.result()
    with Beside(_unpicklable_failure) as call, pytest.raises(BesideError, match="ValueError"):
        call.result()


@forks
def test_leaving_without_the_result_ends_and_reaps_the_copy():
    with Beside(signal.pause) as call:
        pid = call._pid
    assert not call.forked
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)  # reaped: no such child any more


@forks
def test_the_copy_writes_its_own_output_and_never_the_parents_again():
    code = (
        "import sys\n"
        "from hil.pipeline.beside import Beside\n"
        "print('before', end=' ')\n"  # buffered (a pipe), not yet written at the fork
        "sys.stderr.write('err ')\n"
        "print(Beside(print, 'child').result())\n"  # the copy's own line, then the parent's
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # stdout buffered
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 0, proc.stderr
    assert (proc.stdout, proc.stderr) == ("before child\nNone\n", "err ")


# --- the inbox: a copy forked before its inputs exist -------------------------------------------


def _echo(inbox, tail):
    return [inbox.recv(), inbox.recv(), tail]


def _gated(inbox, gate_fd):
    os.read(gate_fd, 1)  # nothing is read from the inbox before the parent opens the gate
    return len(inbox.recv())


def _too_many(inbox):
    inbox.recv()
    return inbox.recv()


@pytest.mark.parametrize("fork", [True, False] if FORKS else [False])
def test_the_inbox_brings_what_was_sent_in_order(fork):
    with Beside(_echo, "tail", fork=fork, inbox=True) as call:
        call.send({"a": 1})
        call.send([2, 3])
        assert call.result() == [{"a": 1}, [2, 3], "tail"]
    with Beside(_too_many, fork=fork, inbox=True) as call, pytest.raises(EOFError):
        call.send("only one")
        call.result()  # the inbox closed: the copy's second recv() sees its end
    with pytest.raises(RuntimeError, match="inbox is closed"):
        call.send("too late")


def test_sending_to_a_call_without_an_inbox_is_an_error():
    with Beside(_double, 1, fork=False) as call, pytest.raises(RuntimeError, match="no inbox"):
        call.send("x")


def _alarm(signum, frame):
    raise TimeoutError("blocked: the send waited for the copy to read")


@forks
def test_a_send_larger_than_the_pipe_returns_before_the_copy_reads_it():
    """The parent sends a run's worth of bytes while the copy is still busy, then goes on."""
    big = b"x" * (8 << 20)  # far beyond a pipe's buffer
    gate_r, gate_w = os.pipe()
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(60)
    try:
        with Beside(_gated, gate_r, inbox=True) as call:
            call.send(big)  # would block for ever if written here: the copy reads after the gate
            os.write(gate_w, b"g")
            assert call.result() == len(big)
        with Beside(_gated, gate_r, inbox=True) as call:
            call.send(big)  # never read: leaving ends the copy and its writer
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
        os.close(gate_r)
        os.close(gate_w)


@forks
def test_a_copy_forked_later_holds_no_other_copys_inbox_open():
    """A copy forked while another copy's inbox is open must not keep that inbox open, or the
    other copy's recv() past the end never ends."""
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(60)
    try:
        with Beside(_too_many, inbox=True) as first:
            first.send("only one")
            with Beside(signal.pause):  # forked while the first copy's inbox is open
                with pytest.raises(EOFError):
                    first.result()  # the inbox closed: the first copy's second recv() sees its end
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
