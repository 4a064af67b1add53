"""The lockstep logger's reordering: timestamp order within one period, arrival order for equal times."""

from __future__ import annotations

import can

from hil.logs.candump import CandumpWriter, TimeOrderedWriter, read_candump_log


def _msg(t: float, can_id: int) -> can.Message:
    return can.Message(timestamp=t, arbitration_id=can_id, data=bytes([can_id & 0xFF]), is_extended_id=False)


def test_frames_within_the_window_are_written_in_time_order(tmp_path):
    path = tmp_path / "can.log"
    writer = TimeOrderedWriter(CandumpWriter(path), window_s=0.001)
    t0 = 1_199_145_600.0
    order = [(0.0, 0x100), (0.0005, 0x101), (0.0, 0x201), (0.0, 0x102), (0.001, 0x100), (0.0015, 0x101)]
    for dt, can_id in order:
        writer.write(_msg(t0 + dt, can_id))
    assert writer.count == len(order)
    writer.close()
    frames = read_candump_log(path)
    assert [f.arbitration_id for f in frames] == [0x100, 0x201, 0x102, 0x101, 0x100, 0x101]


def test_a_frame_later_than_the_window_is_not_moved(tmp_path):
    """Held only one period: a frame older than what was written stays where it arrived."""
    path = tmp_path / "can.log"
    writer = TimeOrderedWriter(CandumpWriter(path), window_s=0.001)
    t0 = 1_199_145_600.0
    for dt, can_id in ((0.0, 0x100), (0.003, 0x102), (0.005, 0x103), (0.001, 0x101)):
        writer.write(_msg(t0 + dt, can_id))
    writer.close()
    text = path.read_text().splitlines()
    # 0x102 was written when 0x103 arrived; 0x101 came 4 ms late and follows it, out of order
    assert [line.split()[2][:3] for line in text] == ["100", "102", "101", "103"]
