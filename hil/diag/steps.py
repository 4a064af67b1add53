"""Scripted diagnostic steps: a scenario's ``[[diag]]`` tables, sent during ``hil run`` by a tester on
the run's bus (udsoncan's connection over can-isotp), each answer checked, pass or fail in the report.

A scenario file may hold any number of steps, in time order::

    [[diag]]
    at_s = 1.0                # when to send, simulated time of the run (0 <= at_s < duration_s)
    request = "22 01 01"      # the request, hexadecimal bytes (1 .. 4095; spaces optional)
    expect = "62 01 01"       # optional: the response must begin with these bytes
    functional = false        # optional: on the functional identifier (a single frame: <= 62 bytes)
    timeout_s = 2.0           # optional: how long to wait for the answer (wall clock), 0.05 .. 60 s

``expect = ""`` expects no answer at all (a suppressed positive response: the step passes when
none comes within ``timeout_s``); without ``expect`` any answer passes and is recorded. A
ResponsePending (``7F xx 78``) is waited through: the step's answer is the one after it.

The tester (:class:`ScriptedTester`) runs in ``hil run``'s process beside the logger, which gives
it the run's clock (the latest frame's time: in lockstep simulated time, in realtime the wall
clock from the first frame); it sends each step when the clock reaches ``at_s``, stamped with that
time. The result of a step (:meth:`ScriptedTester.results`): when it was sent and answered (run
time, s), the answer in hexadecimal, and ``passed``; a step the run ended before (not sent, or not
answered) fails.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import can

from firmware_py.isotp import ISOTP_BUF_SIZE
from hil.diag.client import connection

TABLE_FIELDS = {"at_s", "request", "expect", "functional", "timeout_s"}
DEFAULT_TIMEOUT_S = 2.0
TIMEOUT_RANGE_S = (0.05, 60.0)
FUNCTIONAL_MAX = 62  # a CAN FD single frame's payload
PENDING = 0x78
NEGATIVE = 0x7F


class DiagStepError(ValueError):
    """A ``[[diag]]`` table that cannot be run; the message names the step and the field."""


@dataclass(frozen=True)
class DiagStep:
    at_s: float
    request: bytes
    expect: bytes | None  # None: any answer; b"": no answer
    functional: bool = False
    timeout_s: float = DEFAULT_TIMEOUT_S

    def describe(self) -> str:
        return f"{hex_text(self.request)} at {self.at_s:.3f} s"


def hex_text(data: bytes) -> str:
    return data.hex(" ").upper()


def _hex(value, where: str, allow_empty: bool) -> bytes:
    if not isinstance(value, str):
        raise DiagStepError(f"{where}: must be a string of hexadecimal bytes, got {value!r}")
    try:
        data = bytes.fromhex(value)
    except ValueError:
        raise DiagStepError(f"{where}: not hexadecimal bytes: {value!r}") from None
    if not data and not allow_empty:
        raise DiagStepError(f"{where}: must hold at least one byte")
    return data


def _number(table: dict, key: str, where: str) -> float:
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != value:
        raise DiagStepError(f"{where}{key}: must be a number, got {value!r}")
    return float(value)


def parse_steps(tables, duration_s: float, source: str = "") -> tuple[DiagStep, ...]:
    """The steps of a scenario's ``[[diag]]`` tables, checked (:class:`DiagStepError`, one line)."""
    steps = []
    previous = -1.0
    for i, table in enumerate(tables, start=1):
        where = f"{source}: [[diag]] {i}: " if source else f"[[diag]] {i}: "
        if not isinstance(table, dict):
            raise DiagStepError(f"{where}must be a table")
        unknown = sorted(set(table) - TABLE_FIELDS)
        if unknown:
            raise DiagStepError(f"{where}{unknown[0]}: unknown field (allowed: {sorted(TABLE_FIELDS)})")
        for key in ("at_s", "request"):
            if key not in table:
                raise DiagStepError(f"{where}{key}: required field is missing")
        at_s = _number(table, "at_s", where)
        if not 0.0 <= at_s < duration_s:
            raise DiagStepError(
                f"{where}at_s: must be within the run, 0 <= at_s < {duration_s:g} s, got {at_s:g}"
            )
        if at_s < previous:
            raise DiagStepError(
                f"{where}at_s: the steps must be in time order ({at_s:g} s after {previous:g} s)"
            )
        previous = at_s
        request = _hex(table["request"], f"{where}request", allow_empty=False)
        if len(request) > ISOTP_BUF_SIZE:
            raise DiagStepError(f"{where}request: at most {ISOTP_BUF_SIZE} bytes, got {len(request)}")
        expect = _hex(table["expect"], f"{where}expect", allow_empty=True) if "expect" in table else None
        functional = table.get("functional", False)
        if not isinstance(functional, bool):
            raise DiagStepError(f"{where}functional: must be true or false, got {functional!r}")
        if functional and len(request) > FUNCTIONAL_MAX:
            raise DiagStepError(
                f"{where}request: a functional request is one frame, at most {FUNCTIONAL_MAX} bytes"
            )
        timeout_s = _number(table, "timeout_s", where) if "timeout_s" in table else DEFAULT_TIMEOUT_S
        lo, hi = TIMEOUT_RANGE_S
        if not lo <= timeout_s <= hi:
            raise DiagStepError(f"{where}timeout_s: must be within {lo:g} .. {hi:g} s, got {timeout_s:g}")
        steps.append(DiagStep(at_s, request, expect, functional, timeout_s))
    return tuple(steps)


class StampingBus(can.BusABC):
    """The tester's bus for can-isotp: every frame it sends carries the run's clock (``stamp()``:
    lockstep logs are in simulated time) and is a CAN FD frame with bit rate switch."""

    def __init__(self, bus: can.BusABC, stamp) -> None:
        self._bus = bus
        self._stamp = stamp
        super().__init__(channel=getattr(bus, "channel_info", "tester"))

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        msg.timestamp = self._stamp()
        msg.is_fd = True
        msg.bitrate_switch = True
        self._bus.send(msg, timeout)

    def _recv_internal(self, timeout: float | None):
        return self._bus.recv(timeout), False


class ScriptedTester(threading.Thread):
    """Sends the steps when ``clock()`` (run time, s) reaches each, on two buses ``open_bus()``
    gives (a physical connection, whose stack takes the answers, and a functional one: each
    can-isotp stack reads its own bus); ``stamp()`` is the timestamp of a frame sent now."""

    def __init__(self, steps, open_bus, clock, stamp) -> None:
        super().__init__(name="diag-tester", daemon=True)
        self.steps = tuple(steps)
        self.open_bus = open_bus
        self.stamp = stamp
        self.clock = clock
        self.stop_event = threading.Event()
        self._results: list[dict] = []
        self.error: str | None = None

    def stop(self) -> None:
        self.stop_event.set()

    def run(self) -> None:
        buses, conns = [], {}
        try:
            for functional in (False, True):
                buses.append(self.open_bus())
                buses.append(StampingBus(buses[-1], self.stamp))
                conns[functional] = connection(buses[-1], functional=functional)
                conns[functional].open()
            for step in self.steps:
                while self.clock() < step.at_s:
                    if self.stop_event.wait(0.001):
                        return
                self._results.append(self._do(step, conns[step.functional], conns[False]))
        except Exception as exc:  # noqa: BLE001 - reported as the tester's error, never lost
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            for conn in conns.values():
                try:
                    conn.close()
                except Exception:  # noqa: BLE001, S110 - closing a failed connection
                    pass
            for bus in reversed(buses):  # each wrapper, then the bus it wraps
                bus.shutdown()

    def _do(self, step: DiagStep, send, answers) -> dict:
        for conn in (send, answers):
            conn.empty_rxqueue()
        sent_s = self.clock()
        send.send(step.request)
        answer = None
        deadline = time.monotonic() + step.timeout_s
        while not self.stop_event.is_set():
            left = deadline - time.monotonic()
            if left <= 0:
                break
            frame = answers.wait_frame(timeout=min(left, 0.1))
            if frame is None:
                continue
            if len(frame) >= 3 and frame[0] == NEGATIVE and frame[2] == PENDING:
                deadline = time.monotonic() + step.timeout_s  # P2*: keep waiting for the answer
                continue
            answer = bytes(frame)
            break
        answered_s = self.clock() if answer is not None else None
        if step.expect is None:
            passed = answer is not None
        elif step.expect == b"":
            passed = answer is None
        else:
            passed = answer is not None and answer.startswith(step.expect)
        return _result(step, sent_s, answer, answered_s, passed)

    def results(self) -> list[dict]:
        """One result per step, in order; the steps not reached fail with ``answer`` None."""
        done = list(self._results)
        done += [_result(step, None, None, None, False) for step in self.steps[len(done) :]]
        return done


def _result(step: DiagStep, sent_s, answer: bytes | None, answered_s, passed: bool) -> dict:
    """A step's result as the summary holds it (times in run seconds, bytes in hexadecimal)."""
    return {
        "at_s": step.at_s,
        "request": hex_text(step.request),
        "functional": step.functional,
        "expect": None if step.expect is None else hex_text(step.expect),
        "sent_s": sent_s,
        "answer": None if answer is None else hex_text(answer),
        "answered_s": answered_s,
        "passed": passed,
    }


def step_failures(results: list[dict]) -> list[str]:
    """One sentence per failed step, from its result."""
    out = []
    for i, r in enumerate(results, start=1):
        if r["passed"]:
            continue
        what = f"diagnostic step {i} ({r['request']} at {r['at_s']:.3f} s)"
        if r["sent_s"] is None:
            out.append(f"{what} was not sent: the run ended first")
        elif r["answer"] is None:
            out.append(f"{what} got no answer" + (f", expected {r['expect']}" if r["expect"] else ""))
        elif r["expect"] == "":
            out.append(f"{what} expected no answer, got {r['answer']}")
        else:
            out.append(f"{what} expected {r['expect']}..., got {r['answer']}")
    return out
