"""The driver's seat and occupant: its transmissibility and what its one-way coupling leaves out.

Run by hand: ``python bench/bench_seat.py`` (a few seconds after the kernels are compiled).
Prints the seat's transmissibility peak and its floor apparent mass (``hil.analysis.seat``),
then, on the example ISO 8608 road (``plant/scenarios/iso8608_c.toml``, `paper` model,
compiled loop), the Wk RMS at the floor under the seat and at the seat pan for the passive
car, the float reference and ADD: one-way (as the ride analysis computes it) and with the
seat's reaction fed back on the body taken as a rigid mass at the seat point,
``a' = a M / (M + M_floor(f) - m_static)`` with ``M = 1 / (1/m + r^2/Ixx + p^2/Iyy)``,
an estimate of what the one-way model leaves out (docs/model.md, "Ride metrics").
"""

from __future__ import annotations

import numpy as np
from _timing import no_options  # beside this file: python bench/bench_seat.py

from hil.analysis.iso2631 import WK, weighted
from hil.analysis.ride import SEAT_PITCH_ARM_M, SEAT_ROLL_ARM_M, seat_vertical_accel
from hil.analysis.seat import DRIVER_SEAT, seat_pan_accel
from hil.signals import rms
from hil.sim.compiled import make_controller, run_compiled
from plant.models import damper_for, get_model
from plant.params import PAPER_PARAMS
from plant.scenario import load_scenario

FS_HZ = 1000.0
NFFT = 1 << 15


def main() -> None:
    f_peak, t_peak = DRIVER_SEAT.peak()
    ratio, at_hz = DRIVER_SEAT.dynamic_mass_ratio()
    print(f"transmissibility peak {t_peak:.3f} at {f_peak:.3f} Hz")
    static = DRIVER_SEAT.seated_mass_kg
    print(
        f"seated mass {static:.1f} kg, {100 * static / PAPER_PARAMS.body_mass_kg:.1f} % of the sprung mass; "
        f"its dynamic part at most {100 * ratio:.1f} % of it, at {at_hz:.2f} Hz"
    )
    p = PAPER_PARAMS
    m_seat = 1.0 / (1.0 / p.body_mass_kg + SEAT_ROLL_ARM_M**2 / p.ixx_kgm2 + SEAT_PITCH_ARM_M**2 / p.iyy_kgm2)
    print(f"the body's mass at the seat point {m_seat:.0f} kg")
    sc = load_scenario("plant/scenarios/iso8608_c.toml")
    model = get_model("paper")
    f = np.fft.rfftfreq(NFFT, 1.0 / FS_HZ)
    excess = DRIVER_SEAT.floor_apparent_mass(f) - DRIVER_SEAT.seated_mass_kg
    feedback = m_seat / (m_seat + excess)
    print("| controller | Wk floor, one-way | with the reaction | Wk seat pan, one-way | with the reaction |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for law in ("passive", "semi_active", "add"):
        run = run_compiled(sc, make_controller(law, damper_for(model)), model=model)
        floor = seat_vertical_accel(run)
        fed = np.fft.irfft(np.fft.rfft(floor, NFFT) * feedback, NFFT)[: floor.size]
        cells = []
        for a in (floor, fed):
            cells.append(rms(weighted(a, FS_HZ, WK)))
        for a in (floor, fed):
            cells.append(rms(weighted(seat_pan_accel(a, FS_HZ), FS_HZ, WK)))
        print(
            f"| {law} | {cells[0]:.4f} | {cells[1]:.4f} ({100 * (cells[1] / cells[0] - 1):+.1f} %) | "
            f"{cells[2]:.4f} | {cells[3]:.4f} ({100 * (cells[3] / cells[2] - 1):+.1f} %) |"
        )


if __name__ == "__main__":
    no_options(__doc__)
    main()
