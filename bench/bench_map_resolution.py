"""Eq 35's overshoot by map resolution: tables of docs/mr_damper.md ("Map resolution and eq 35's overshoot").

Run by hand: ``python bench/bench_map_resolution.py`` (about 5 s on one core). For the
paper's 0/1/2/3 A map and uniform maps of 0.5, 0.25, 0.1 and 0.05 A it measures, with
:func:`hil.port.map_resolution.measure_resolutions`, the force the damper delivers at the
current eq 35 commands against the desired force, over desired forces spread evenly
inside the damper's range (200 per velocity) at

* the map's own velocity breakpoints from 5 mm/s to 3 m/s (18; eq 35's interpolation in
  current alone), and
* 200 log-spaced velocities on the 0.5 mm/s LSB from 5 mm/s to 3 m/s (plus the map's
  linear interpolation in velocity between its 41 breakpoints),

for the float reference and for the integer firmware on the calibration ``hil calibrate``
writes for the same map. Excess = delivered / desired - 1.
"""

from __future__ import annotations

import numpy as np
from _timing import no_options  # beside this file: python bench/bench_map_resolution.py

from hil.port.map_resolution import MapOvershoot, measure_resolutions
from plant.mr_damper import MRDamper


def pct(x: float) -> str:
    return f"{100.0 * x:.1f}"


def band(o, mask) -> str:
    e = o.excess[mask]
    return f"{pct(e.max())} / {pct(np.sqrt(np.mean(e**2)))}" if e.size else "-"


def main() -> None:
    damper = MRDamper.from_design()
    grids = {g: measure_resolutions(damper, grid=g) for g in ("breakpoints", "dense")}
    labels = list(grids["dense"])

    print("Relative excess F(v, I_cmd) / Fd - 1, % (max / RMS), float reference and firmware")
    print()
    print(
        "| map | curves | breakpoints, float | breakpoints, firmware | dense, float | dense, firmware "
        "| largest excess (dense, float) at |"
    )
    print("| --- | ---: | ---: | ---: | ---: | ---: | --- |")
    for label in labels:
        bp: MapOvershoot = grids["breakpoints"][label]
        dn: MapOvershoot = grids["dense"][label]
        w = dn.reference.worst()
        print(
            f"| {label} | {dn.n_curves} "
            f"| {pct(bp.reference.max_excess)} / {pct(bp.reference.rms_excess)} "
            f"| {pct(bp.firmware.max_excess)} / {pct(bp.firmware.rms_excess)} "
            f"| {pct(dn.reference.max_excess)} / {pct(dn.reference.rms_excess)} "
            f"| {pct(dn.firmware.max_excess)} / {pct(dn.firmware.rms_excess)} "
            f"| {1000 * w['velocity_mps']:.1f} mm/s, Fd {w['desired_force_n']:.0f} N, "
            f"I {1000 * w['current_a']:.0f} mA |"
        )
    print()
    print("By commanded current and velocity (dense grid, float reference), % (max / RMS):")
    print()
    print(
        "| map | I < 1 A | I >= 1 A | 0.25 A <= I <= 0.7 A: min..max | v >= 50 mm/s "
        "| largest excess, N (at) | mean excess |"
    )
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for label in labels:
        o = grids["dense"][label].reference
        i, v = o.current_a, o.velocity_mps
        mid = (i >= 0.25) & (i <= 0.7)
        excess_n = o.delivered_force_n - o.desired_force_n
        k = int(np.argmax(excess_n))
        print(
            f"| {label} | {band(o, i < 1.0)} | {band(o, i >= 1.0)} "
            f"| {pct(o.excess[mid].min())}..{pct(o.excess[mid].max())} | {band(o, v >= 0.05)} "
            f"| {excess_n[k]:.0f} ({1000 * v[k]:.1f} mm/s, {1000 * i[k]:.0f} mA) | {pct(o.excess.mean())} |"
        )
    print()
    print("Firmware against the float reference on the same inputs (the integer path's extra error):")
    print()
    print(
        "| map | grid | max abs(I_fw - I_ref), mA | max abs(F_fw - F_ref), N "
        "| max abs(excess_fw - excess_ref), pp (at) |"
    )
    print("| --- | --- | ---: | ---: | ---: |")
    for label in labels:
        for g in ("breakpoints", "dense"):
            m = grids[g][label]
            d = np.abs(m.firmware.excess - m.reference.excess)
            k = int(np.argmax(d))
            df = np.max(np.abs(m.firmware.delivered_force_n - m.reference.delivered_force_n))
            v_mm, fd = 1000 * m.reference.velocity_mps[k], m.reference.desired_force_n[k]
            print(
                f"| {label} | {g} | {m.firmware_current_diff_ma:.2f} | {df:.1f} | {100 * d[k]:.2f} "
                f"({v_mm:.1f} mm/s, Fd {fd:.0f} N) |"
            )


if __name__ == "__main__":
    no_options(__doc__)
    main()
