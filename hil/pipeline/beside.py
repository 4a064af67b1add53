"""A call run in a forked copy of this process while this one goes on: ``hil sim`` draws a scenario's
figures beside its runs and sensitivity runs, the two largest parts of the command, on two processors.

The copy is a plain ``os.fork``: it has every module and every array of the parent already (no
start-up, no pickling of the arguments), computes what the parent would, and sends back the call's
return value or its exception through a pipe (pickled). The parent's output buffers are flushed
before the fork, so that the copy's start empty: what it prints is its own, never the parent's
lines again. It flushes them and leaves by ``os._exit``, without running the parent's exit
handlers. Where a process does not fork safely (Windows has no ``fork``;
macOS's system libraries may not survive one, which is why CPython spawns there) the call runs
in this process when its result is asked for, as if it had never been sent away.

With ``inbox=True`` the copy can start before its inputs exist: the call gets an inbox first,
whose ``recv()`` returns, in order, what the parent sends it meanwhile (:meth:`Beside.send`: pickled
through a second pipe, written by a thread of the parent's, so that the parent goes on while the
copy is still busy). ``hil sim`` forks its figures' copy before the cars run: the copy imports
matplotlib while the parent runs them and imports scipy.
"""

from __future__ import annotations

import os
import pickle
import sys
import threading
import traceback

#: True where :class:`Beside` forks (else the call runs in this process, when asked for).
FORKS = hasattr(os, "fork") and sys.platform != "darwin"
#: The parent's ends of the pipes of every running copy: a copy forked later closes them, so
#: that it holds no other copy's inbox open (its recv() past the end must see the end of it).
_PARENT_FDS: set[int] = set()


class BesideError(RuntimeError):
    """The forked call failed with an exception that could not be sent back as it was."""


class Beside:
    """``fn(*args)`` started in a forked process; :meth:`result` waits for its return value (or
    raises its exception). Use as a context manager, so that the process is ended and reaped if
    the parent leaves before asking (an exception of its own, an interrupt). ``inbox=True``:
    ``fn(inbox, *args)``, the inbox's ``recv()`` returning what :meth:`send` sent, in order."""

    def __init__(self, fn, *args, fork: bool = FORKS, inbox: bool = False) -> None:
        self._call = (fn, args)
        self._pid = None
        self._sent: list | None = [] if inbox else None  # in this process: kept for the call
        self._inbox_fd = None
        self._writer: threading.Thread | None = None
        self._done = False  # the result asked for, or the call closed: nothing more to send
        if not fork:
            return
        for stream in (sys.stdout, sys.stderr):  # nothing of the parent's left in the copy's buffers
            stream.flush()
        read_fd, write_fd = os.pipe()
        inbox_read, inbox_write = os.pipe() if inbox else (None, None)
        pid = os.fork()
        if pid == 0:  # the copy
            for fd in _PARENT_FDS:
                os.close(fd)
            _PARENT_FDS.clear()
            os.close(read_fd)
            if inbox:
                os.close(inbox_write)
                args = (_PipeInbox(inbox_read), *args)
            _child(write_fd, fn, args)  # never returns
        os.close(write_fd)
        if inbox:
            os.close(inbox_read)
            self._inbox_fd = inbox_write
            _PARENT_FDS.add(inbox_write)
        self._pid, self._read_fd = pid, read_fd
        _PARENT_FDS.add(read_fd)

    def send(self, obj) -> None:
        """Hand ``obj`` to the call's inbox (``inbox=True`` only). Forked, it is pickled now and
        written by a thread (after what was sent before it), so that this returns at once."""
        if self._sent is None:
            raise RuntimeError("Beside.send: this call has no inbox (inbox=True)")
        if self._done:
            raise RuntimeError("Beside.send: the result was asked for, the inbox is closed")
        if self._pid is None:
            self._sent.append(obj)
            return
        data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
        frame = len(data).to_bytes(8, "little") + data
        before = self._writer
        self._writer = threading.Thread(target=_write, args=(self._inbox_fd, frame, before), daemon=True)
        self._writer.start()

    @property
    def forked(self) -> bool:
        """True when the call runs in another process."""
        return self._pid is not None

    def result(self):
        """The call's return value: the forked process's, or the call made here and now. Nothing
        can be sent after it is asked for: the inbox is closed first."""
        self._done = True
        if self._pid is None:
            fn, args = self._call
            if self._sent is not None:
                args = (_ListInbox(self._sent), *args)
            return fn(*args)
        self._close_inbox()  # nothing more is sent: the copy's recv() past the end sees it
        _PARENT_FDS.discard(self._read_fd)
        with os.fdopen(self._read_fd, "rb") as pipe:
            data = pipe.read()
        _, status = os.waitpid(self._pid, 0)
        self._pid = None
        if not data:
            raise BesideError(f"the forked process ended without a result ({_status_text(status)})")
        ok, value = pickle.loads(data)
        if ok:
            return value
        raise value

    def close(self) -> None:
        """End the forked process if it still runs (its result no longer wanted) and reap it."""
        self._done = True
        if self._pid is None:
            return
        pid, self._pid = self._pid, None
        _PARENT_FDS.discard(self._read_fd)
        os.close(self._read_fd)
        try:
            os.kill(pid, 9)
        except ProcessLookupError:
            pass
        os.waitpid(pid, 0)
        self._close_inbox()

    def _close_inbox(self) -> None:
        """The writer thread done (the copy read it all, or is gone: the write failed), the pipe closed."""
        if self._writer is not None:
            self._writer.join()
            self._writer = None
        if self._inbox_fd is not None:
            _PARENT_FDS.discard(self._inbox_fd)
            os.close(self._inbox_fd)
            self._inbox_fd = None

    def __enter__(self) -> Beside:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _ListInbox:
    """The inbox of a call run in this process: what was sent, in order."""

    def __init__(self, items: list) -> None:
        self._items = iter(items)

    def recv(self):
        try:
            return next(self._items)
        except StopIteration:
            raise EOFError("Beside: nothing more was sent") from None


class _PipeInbox:
    """The copy's inbox: length-prefixed pickles read from the parent's pipe."""

    def __init__(self, fd: int) -> None:
        self._pipe = os.fdopen(fd, "rb")

    def recv(self):
        head = self._pipe.read(8)
        if len(head) < 8:
            raise EOFError("Beside: nothing more was sent")
        data = self._pipe.read(int.from_bytes(head, "little"))
        return pickle.loads(data)


def _write(fd: int, frame: bytes, before: threading.Thread | None) -> None:
    """Write ``frame`` to ``fd`` after the thread ``before`` (the frame sent before) is done."""
    if before is not None:
        before.join()
    view = memoryview(frame)
    try:
        while view:
            view = view[os.write(fd, view) :]
    except OSError:  # the copy is gone (BrokenPipeError): result() or close() says what became of it
        pass


def _child(write_fd: int, fn, args) -> None:
    code = 0
    try:
        try:
            payload = pickle.dumps((True, fn(*args)))
        except BaseException as exc:  # noqa: B036 - the parent re-raises it, whatever it is
            code = 1
            try:
                payload = pickle.dumps((False, exc))
            except Exception:
                text = "".join(traceback.format_exception(exc))
                payload = pickle.dumps((False, BesideError(f"the forked call failed:\n{text}")))
        with os.fdopen(write_fd, "wb") as pipe:
            pipe.write(payload)
    except BaseException:  # noqa: B036 - the parent sees the empty pipe and the status
        code = 2
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except BaseException:  # noqa: B036 - a closed stream: nothing to write
                pass
        os._exit(code)


def _status_text(status: int) -> str:
    if os.WIFSIGNALED(status):
        return f"killed by signal {os.WTERMSIG(status)}"
    return f"exit status {os.WEXITSTATUS(status)}"
