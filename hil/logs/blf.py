"""Vector BLF (binary logging format) logs, through python-can's ``can.BLFWriter`` and ``can.BLFReader``.

A BLF file is a header (with the start and stop of the measurement as a date and time
to the millisecond, and the file's size) and zlib-compressed containers of objects, one
per frame, each with its time in integer nanoseconds after the start.

What it keeps: identifier and its format, FD, BRS, ESI, data, remote frames with their
DLC, error frames with their class bits (the identifier) and data, the channel as a
number (1-based in the file), the direction (Rx/Tx), and times to the nanosecond. What
it does not: channel names (:mod:`hil.logs.frames`).

Timestamps: python-can's writer takes a float of epoch seconds, which holds about
0.24 us, and starts the file at the first frame truncated to the millisecond. Here the
writer is given the frames' times as float seconds after that start (exact to the ns for
spans up to 10**6 s, and checked) and told the start afterwards; the reader is told a
start of 0 and adds the header's start in integer ns. Both are public attributes of
python-can's classes (``start_timestamp``, ``stop_timestamp``); the objects are its own.
A log starting before 1990 (e.g. times from 0, as python-can's relative logs) keeps its
times as offsets from 0: the header's date cannot hold such a start.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Iterable, Iterator
from itertools import chain

from hil.logs.candump import NS_PER_S, LogFormatError, LogFrame
from hil.logs.frames import ChannelNumbers, LogWriteError, checked, frame_to_message, message_to_frame

EXTENSION = ".blf"
NS_PER_MS = 1_000_000
MS_PER_S = 1_000
TIMESTAMP_PRECISION_NS = 1
# python-can's header date: times before 1990-01-01 (631152000 s) are written as no date
BLF_EARLIEST_START_S = 631_152_000
# the writer's float offset is made exact by adding half a nanosecond before its truncation
HALF_NS_S = 0.5 / NS_PER_S
FILE_HEADER_SIZE = 144  # python-can's header, whose file size stays this until stop() writes it


def write_blf(frames: Iterable[LogFrame], path) -> int:
    """Write ``frames`` (time-ordered per channel) as a BLF file at ``path``; returns their count."""
    import can

    frames = iter(frames)
    first = next(frames, None)
    if first is None:
        raise LogFormatError(f"{path}: no frames to write")
    start_ns = first.timestamp_ns - first.timestamp_ns % NS_PER_MS
    if start_ns < BLF_EARLIEST_START_S * NS_PER_S:
        start_ns = 0
    channels = ChannelNumbers()
    count = 0
    last_ns = start_ns
    with can.BLFWriter(str(path)) as writer:
        writer.start_timestamp = 0.0  # object times = int(timestamp * 1e9): the offsets below
        for frame in chain((first,), frames):
            msg = frame_to_message(frame, start_ns, channels)
            offset_ns = frame.timestamp_ns - start_ns
            msg.timestamp = offset_ns / NS_PER_S + HALF_NS_S
            if int(msg.timestamp * 1e9) != offset_ns:  # python-can's own conversion
                raise LogWriteError(
                    f"frame {frame.line}: {offset_ns / NS_PER_S:.9f} s after the start is too long a span "
                    "for nanosecond times in BLF through python-can"
                )
            writer.on_message_received(msg)
            last_ns = max(last_ns, frame.timestamp_ns)
            count += 1
        # the header's start and stop dates (ms), written by stop()
        writer.start_timestamp = start_ns / NS_PER_S
        writer.stop_timestamp = last_ns / NS_PER_S
    return count


def _iter_messages(path) -> Iterator[LogFrame]:
    import can

    actual_size = os.stat(path).st_size
    try:
        reader = can.BLFReader(str(path))
    except (struct.error, can.io.blf.BLFParseError):
        raise LogFormatError(f"{path}: not a BLF file (no 'LOGG' file header)") from None
    with reader:
        if reader.file_size == FILE_HEADER_SIZE and actual_size > FILE_HEADER_SIZE:
            raise LogFormatError(f"{path}: not closed: its header was never completed (no file size)")
        if actual_size < reader.file_size:
            raise LogFormatError(
                f"{path}: truncated: its header gives {reader.file_size} bytes, the file has {actual_size}"
            )
        start_ns = round(reader.start_timestamp * MS_PER_S) * NS_PER_MS
        reader.start_timestamp = 0.0  # the messages' timestamps: offsets, exact to the ns
        index = 0
        messages = iter(reader)
        while True:
            try:
                msg = next(messages, None)
            except (struct.error, zlib.error, can.io.blf.BLFParseError) as exc:
                raise LogFormatError(
                    f"{path}: corrupt BLF data after frame {index}: {exc or 'bad object'}"
                ) from None
            if msg is None:
                return
            index += 1
            yield message_to_frame(msg, index, start_ns + round(msg.timestamp * NS_PER_S), path)


def iter_blf_log(path) -> Iterator[LogFrame]:
    """The frames of a BLF file, one container at a time (python-can's ``BLFReader``), checked.

    Objects other than CAN frames (markers, other buses) are skipped, as python-can does;
    a file shorter than its header says (truncated), or never closed, a bad
    object, a time going backwards on a channel, or no frame at all raise
    :class:`hil.logs.candump.LogFormatError`.
    """
    return checked(_iter_messages(path), path)
