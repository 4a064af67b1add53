"""The model-in-the-loop run as one compiled kernel: plant and float controller, no Python per tick.

:func:`run_compiled` computes what :func:`hil.sim.mil.run_mil` computes, for the float
controllers whose laws :mod:`hil.control.laws` computes, and returns the same
:class:`~hil.sim.mil.RunResult`:

* :class:`~hil.control.reference.PassiveController` (OE dampers; the plant's open-loop
  kernel, as in ``run_mil``);
* :class:`~hil.control.reference.SkyhookReference`: modified skyhook (eq 36), current
  generator (eq 35) on the controller's own damper map, low-velocity blend;
* the family of :mod:`hil.control.family`: fixed current, on-off and continuous skyhook,
  groundhook, hybrid, ADD and mixed SH-ADD, each with the gains of the controller object.

Same tick, same order, same arithmetic: at tick ``k`` the controller reads the plant's
body and wheel velocities at ``t_k`` (unquantised, as ``run_mil`` hands them over), its
command is applied over ``[t_{k+1}, t_{k+2}]`` with the default one-tick transport delay
(``command_delay_ticks=1``) or over ``[t_k, t_{k+1}]`` without it, and the plant
advances through the same kernel (``plant.vehicle._advance``) with the same sub-steps.
The right-hand side is the plant's own, inlined (``plant.vehicle._derivatives_inline``, the
copy of ``plant.vehicle._derivatives`` the plant's RK4 loop inlines), the output row the
plant's compiled ``_fill_outputs``. The controller step is the one the controller objects
call in ``run_mil``, :func:`hil.control.laws.control_step` (every law, the current generator
and its map lookup), inlined. Written again here, operation for operation, is the RK4 period
(``plant.vehicle._advance``), with what only the fast setting does (the last derivative
reused, the ETDRK4 force stages) and its arrays allocated once per run.
``tests/test_compiled.py`` holds every law, both models and the three built-in scenarios
to the Python loop: the traces are equal bit for bit.

Speed: ``n_substeps="fast"`` (:data:`FAST`) is the setting for sweeps: 2 RK4 sub-steps per
period, more in a period whose coil current makes the MR damper stiff and as many as the
damper's own dynamics need (:func:`substep_thresholds`: 4 under `vehicle`'s force lag), for
the laws of :data:`FAST_LAWS`, whose RMS metrics then stay within 0.1 % of the 8-sub-step run
(``tests/test_compiled.py``; the measured differences in ``docs/model.md``, "The compiled
loop"); the switching laws keep 8, which the sub-step count of :func:`run_compiled_counted`
shows.

A controller of any other class (the integer firmware, a subclass of the above) is
refused with :class:`UnsupportedController`; :func:`supports` says beforehand.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from hil.control.family import (
    CONTROLLERS,
    AccelerationDrivenDamper,
    FixedCurrentController,
    Groundhook,
    HybridSkyGround,
    MixedSkyhookADD,
    SkyhookContinuous,
    SkyhookOnOff,
)
from hil.control.laws import (
    LAW_FIXED,
    LAW_HYBRID,
    LAW_SKYHOOK_MODIFIED,
    control_step,
)
from hil.control.reference import PassiveController, SkyhookReference
from hil.sim.mil import COMMAND_DELAY_TICKS, RunResult, make_plant, run_mil
from plant.kernel_cache import cached_kernel, specialise
from plant.models import ModelConfig, get_model
from plant.mr_damper import MRDamper, mr_damper_force_slope
from plant.params import PAPER_PARAMS, VehicleParams
from plant.scenario import Scenario
from plant.vehicle import (
    _A_LAG,
    _A_VS,
    _P_COIL,
    _P_IMAX,
    _P_LN,
    _P_LSTEP,
    _P_LTAB,
    _P_TAU,
    _P_VSUP,
    _VEHICLE_PARTS,
    _X_FIELD,
    _X_FORCE,
    CONTROL_PERIOD_S,
    DAMPER_MR,
    DEFAULT_SUBSTEPS,
    EDGE_TOLERANCE_M,
    N_OUTPUTS,
    _derivatives_inline,
    _fill_outputs,
    coil_inductance,
    coil_resistance,
    coil_voltage,
    fluid_scales,
    model_params,
    uses_vehicle_parts,
)

#: ``n_substeps`` of the fast setting (sweeps): see :func:`substep_thresholds`, docs/model.md.
FAST = "fast"
#: Fewest RK4 sub-steps per 1 ms period of the fast setting.
FAST_MIN_SUBSTEPS = 2
#: Largest ``h lambda`` of the damper's stiffest mode that the fast setting's sub-step ``h`` may reach
#: (RK4 is stable on the negative real axis up to 2.785; 0.9 is the accuracy the laws of
#: :data:`FAST_LAWS` need for 0.1 %: at 1.0 `vehicle`'s 1 A on the class C road was 0.1003 % off,
#: docs/model.md).
FAST_STIFFNESS_LIMIT = 0.9
#: Largest ``h lambda`` of the damper dynamics' fastest mode (the force lag's ``1 / tau_min``, the
#: field lag's ``1 / (G L)``) that the fast setting's sub-step may reach: 1.0 keeps the laws of
#: :data:`FAST_LAWS` within 0.1 % on `vehicle` (4 sub-steps per period at its 0.25 ms floor);
#: at 2.0 (2 sub-steps) the jerk was 1.6 % off, at 1.33 (3) 0.31 % (docs/model.md). The laws of
#: :data:`FORCE_LAG_EXACT_LAWS` solve the force lag's relaxation exactly, so for them the limit
#: holds the field lag and the fluid column's spring only.
FAST_DYNAMICS_LIMIT = 1.0
#: Points of the current grid :func:`substep_thresholds` finds its currents on.
CURRENT_GRID_POINTS = 3001
#: Half-width of the velocity difference giving the damper's slope at zero velocity (m/s).
SLOPE_DV_MPS = 1e-6

#: The laws whose fast runs keep every RMS metric within 0.1 % of the 8-sub-step run (both models,
#: the built-in scenarios and the ISO 8608 class C road: tests/test_compiled.py). The switching laws
#: (on-off skyhook, groundhook, ADD, SH-ADD) and the continuous skyhook (2.05 % off on `paper`'s class
#: C road) are not among them: ``n_substeps="fast"`` runs them at the default sub-steps.
FAST_LAWS = frozenset({LAW_SKYHOOK_MODIFIED, LAW_FIXED, LAW_HYBRID})
#: The laws of :data:`FAST_LAWS` whose fast runs under the damper's force lag integrate the damper
#: forces by ETDRK4 (:func:`_etd_stage`), which lifts the force lag's floor off the step: 2.05 to
#: 4 sub-steps instead of 4, every RMS metric within 0.06 % on `vehicle` (docs/model.md). The hybrid
#: is not among them: its jerk on `roll` is 0.108 % off at the 2.06 sub-steps ETDRK4 gives it and
#: 0.090 % at 3, against 0.094 % on RK4's 4, so it keeps RK4 there.
FORCE_LAG_EXACT_LAWS = frozenset({LAW_SKYHOOK_MODIFIED, LAW_FIXED})
#: The convergence rule at the default sub-steps: every law's seven RMS metrics
#: (``hil.analysis.metrics.RMS_METRICS``) move by at most this fraction between
#: ``DEFAULT_SUBSTEPS`` and twice as many, both models, the built-in scenarios and the ISO 8608
#: class C road at 72 km/h (tests/test_substep_convergence.py; docs/model.md, "The compiled loop").
SUBSTEP_CONVERGENCE_TOLERANCE = 1e-3

#: Controller names :func:`run_compiled` builds itself (on the plant's damper map): the family's
#: laws, ``passive`` and ``semi_active`` (the reference, as ``hil sim`` names it; ``reference`` too).
CONTROLLER_NAMES = ("passive", "semi_active", "reference", *CONTROLLERS)


class UnsupportedController(TypeError):
    """The controller's law is not compiled here (run it with :func:`hil.sim.mil.run_mil`)."""


@dataclass(frozen=True)
class _Law:
    code: int
    gains: np.ndarray


#: The controller classes whose ``step`` is their law's :func:`hil.control.laws.control_step`
#: (exact classes only: a subclass may have changed the law).
_COMPILED_CLASSES = (
    SkyhookReference,
    FixedCurrentController,
    SkyhookOnOff,
    SkyhookContinuous,
    Groundhook,
    HybridSkyGround,
    AccelerationDrivenDamper,
    MixedSkyhookADD,
)


def _law_of(controller) -> _Law | None:
    """The kernel's law and gains for ``controller``; None for the passive car."""
    kind = type(controller)
    if kind is PassiveController:
        return None
    if kind in _COMPILED_CLASSES:
        return _Law(int(controller.law), np.asarray(controller.gains(), dtype=np.float64))
    raise UnsupportedController(
        f"run_compiled: no compiled law for {kind.__module__}.{kind.__qualname__} "
        f"(name {getattr(controller, 'name', '?')!r}); run it with hil.sim.mil.run_mil"
    )


def supports(controller) -> bool:
    """True when :func:`run_compiled` runs ``controller`` (an object or one of :data:`CONTROLLER_NAMES`)."""
    if isinstance(controller, str):
        return controller in CONTROLLER_NAMES
    try:
        _law_of(controller)
    except UnsupportedController:
        return False
    return True


def make_controller(name: str, damper: MRDamper):
    """The controller called ``name`` (:data:`CONTROLLER_NAMES`) on ``damper``'s characteristic curves."""
    if name == "passive":
        return PassiveController()
    if name in ("semi_active", "reference"):
        return SkyhookReference(damper.characteristic_curves())
    if name in CONTROLLERS:
        return CONTROLLERS[name](damper.characteristic_curves())
    raise ValueError(f"controller: {name!r} is not one of {', '.join(CONTROLLER_NAMES)}")


# --- the kernel ------------------------------------------------------------------------------


@numba.njit(inline="always", error_model="numpy")
def _current_rates(x, i_cmd, p, out):
    """The coil-current rows ``out[14:18]`` of ``plant.vehicle._derivatives`` (lag or coil), step for step."""
    for c in range(4):
        icmd = i_cmd[c]
        if icmd < 0.0:
            icmd = 0.0
        elif icmd > p[_P_IMAX]:
            icmd = p[_P_IMAX]
        if _VEHICLE_PARTS and p[_P_COIL] > 0.0:
            i = x[14 + c]
            res = coil_resistance(x, c, p)
            ld = coil_inductance(i, p[_P_LSTEP], p, _P_LTAB, int(p[_P_LN]))
            u = coil_voltage(i, icmd, res, ld, p[_P_TAU], p[_P_VSUP])
            out[14 + c] = (u - res * i) / ld
        else:
            out[14 + c] = (icmd - x[14 + c]) / p[_P_TAU]


@numba.njit(inline="always", error_model="numpy")
def _advance(
    x, t0, period, n_sub, i_cmd, p, road_s, road_z, road_n, offset, speed, mr, kind, dx, buf, aux, reuse,
    lag, lw,
):  # fmt: skip
    """``plant.vehicle._advance`` step for step (RK4, ``n_sub`` sub-steps); its arrays in ``buf``, ``aux``.

    ``reuse`` (the fast setting): the first stage is the derivative the last period ended with
    (``dx``, at the same state and time to rounding) with its coil-current rows for the new
    command, instead of a new evaluation: one evaluation of ``4 n_sub + 1`` saved.

    ``lag`` (the fast setting under the damper's force lag, the laws of
    :data:`FORCE_LAG_EXACT_LAWS`): the damper forces ``x[22:26]`` take ETDRK4 (:func:`_etd_stage`),
    the relaxation ``-F / tau`` at the sub-step's start solved exactly, so the force lag's
    ``1 / tau_min`` no longer sets the step; ``lw`` its scratch rows. The other states take RK4
    as before.
    """
    n = x.shape[0]
    h = period / n_sub
    tol = EDGE_TOLERANCE_M
    k1 = buf[0]
    k2 = buf[1]
    k3 = buf[2]
    k4 = buf[3]
    xt = buf[4]
    for s in range(n_sub):
        t = t0 + s * h
        if reuse and s == 0:
            for j in range(n):
                k1[j] = dx[j]
            _current_rates(x, i_cmd, p, k1)
        else:
            _derivatives_inline(t, x, i_cmd, p, road_s, road_z, road_n, offset, speed, mr, kind, k1, aux, tol)
        for j in range(n):
            xt[j] = x[j] + 0.5 * h * k1[j]
        if lag:
            _etd_stage(0, h, x, k1, xt, aux, lw)
        _derivatives_inline(
            t + 0.5 * h, xt, i_cmd, p, road_s, road_z, road_n, offset, speed, mr, kind, k2, aux, tol
        )
        if lag:
            _etd_stage(1, h, x, k2, xt, aux, lw)
        for j in range(n):
            xt[j] = x[j] + 0.5 * h * k2[j]
        if lag:
            _etd_stage(2, h, x, k2, xt, aux, lw)
        _derivatives_inline(
            t + 0.5 * h, xt, i_cmd, p, road_s, road_z, road_n, offset, speed, mr, kind, k3, aux, tol
        )
        if lag:
            _etd_stage(3, h, x, k3, xt, aux, lw)
        for j in range(n):
            xt[j] = x[j] + h * k3[j]
        if lag:
            _etd_stage(4, h, x, k3, xt, aux, lw)
        _derivatives_inline(
            t + h, xt, i_cmd, p, road_s, road_z, road_n, offset, speed, mr, kind, k4, aux, -tol
        )
        if lag:
            _etd_stage(5, h, x, k4, xt, aux, lw)
        for j in range(n):
            x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        if lag:
            _etd_stage(6, h, x, k4, xt, aux, lw)
    t_end = t0 + n_sub * h
    _derivatives_inline(t_end, x, i_cmd, p, road_s, road_z, road_n, offset, speed, mr, kind, dx, aux, tol)


#: Below this ``|h lambda|`` the exponential stages' weights come from their series (the closed
#: forms cancel: 24 eps / |z|^3 of relative error), to the power :data:`_ETD_TERMS` - 1.
_ETD_SERIES_BELOW = 0.2
_ETD_TERMS = 11


@numba.njit(inline="always", error_model="numpy")
def _etd_weights(z):
    """ETDRK4's weights over ``h`` at ``z = -h lambda``: the update's ``f1, f2, f3`` (``h / 6`` each at 0).

    ``f1 = (-4 - z + e^z (4 - 3z + z^2)) / z^3``, ``f2 = (2 + z + e^z (z - 2)) / z^3``,
    ``f3 = (-4 - 3z - z^2 + e^z (4 - z)) / z^3``; near 0 their series
    ``sum_m (m+1)^2 z^m / (m+3)!``, ``sum_m (m+1) z^m / (m+3)!``, ``sum_m (1-m) z^m / (m+3)!``.
    """
    if abs(z) < _ETD_SERIES_BELOW:
        f1 = 0.0
        f2 = 0.0
        f3 = 0.0
        term = 1.0 / 6.0  # z^m / (m+3)!
        for m in range(_ETD_TERMS):
            f1 += (m + 1) * (m + 1) * term
            f2 += (m + 1) * term
            f3 += (1 - m) * term
            term *= z / (m + 4)
        return f1, f2, f3
    e = math.exp(z)
    z3 = z * z * z
    return (
        (-4.0 - z + e * (4.0 - 3.0 * z + z * z)) / z3,
        (2.0 + z + e * (z - 2.0)) / z3,
        (-4.0 - 3.0 * z - z * z + e * (4.0 - z)) / z3,
    )


@numba.njit(inline="always", error_model="numpy")
def _etd_stage(step, h, x, k, xt, aux, lw):
    """One step of ETDRK4 (Cox and Matthews 2002) for the damper forces ``x[22:26]``.

    Each force ``F`` splits its rate into ``-lambda F + N`` with ``lambda = 1 / tau`` of the
    sub-step's start (``aux``'s force-lag rate after the first evaluation), ``N = dF/dt + lambda F``
    at each stage. With ``E = exp(-lambda h / 2)`` and ``Q = (E - 1) / -lambda`` the stages are
    ``a = E F + Q N1``, ``b = E F + Q N2``, ``c = E a + Q (2 N3 - N1)`` and the step
    ``E^2 F + h (f1 N1 + 2 f2 (N2 + N3) + f3 N4)`` (:func:`_etd_weights`): RK4 when ``lambda`` is 0,
    and the relaxation's convolution with a forcing that varies in time integrated with its own
    exponential weights, so ``h lambda`` may exceed 1. ``lw`` rows: 0 lambda, 1 E, 2-4 N1-N3,
    5 the start's F, 6 N4, 7 a, 8 Q. ``step`` says where in the sub-step it is called (0: after
    RK4's second-stage state, 1: after the second evaluation, ... 6: after RK4's update).
    """
    for c in range(4):
        j = _X_FORCE + c
        if step == 0:
            lam = aux[c, _A_LAG]
            z = -0.5 * h * lam
            lw[0, c] = lam
            lw[1, c] = math.exp(z)
            lw[8, c] = h * math.expm1(z) / (2.0 * z) if z != 0.0 else 0.5 * h
            lw[5, c] = x[j]
            lw[2, c] = k[j] + lam * x[j]
            xt[j] = lw[1, c] * x[j] + lw[8, c] * lw[2, c]
            lw[7, c] = xt[j]
        elif step == 1:  # N2 at the stage just evaluated (xt its state)
            lw[3, c] = k[j] + lw[0, c] * xt[j]
        elif step == 2:
            xt[j] = lw[1, c] * x[j] + lw[8, c] * lw[3, c]
        elif step == 3:  # N3
            lw[4, c] = k[j] + lw[0, c] * xt[j]
        elif step == 4:
            xt[j] = lw[1, c] * lw[7, c] + lw[8, c] * (2.0 * lw[4, c] - lw[2, c])
        elif step == 5:  # N4
            lw[6, c] = k[j] + lw[0, c] * xt[j]
        else:
            f1, f2, f3 = _etd_weights(-h * lw[0, c])
            e = lw[1, c]
            x[j] = e * e * lw[5, c] + h * (f1 * lw[2, c] + 2.0 * f2 * (lw[3, c] + lw[4, c]) + f3 * lw[6, c])


@cached_kernel(error_model="numpy")
def _closed_loop(
    x, dx, aux, n, period, n_sub, thresholds, lag, delay, p, road_s, road_z, road_n, offset, speed, mr,
    kind, law, g, v_grid, force_table, currents, trace, desired,
):  # fmt: skip
    """``run_mil``'s tick loop: sensors at t_k, controller, plant over [t_k, t_k+1], output row k+1.

    ``n_sub`` sub-steps per period; with ``thresholds`` (not empty) ``n_sub + j`` in a period
    whose highest coil current (at its start or commanded) exceeds ``thresholds[:j]``.
    Returns the number of sub-steps taken.
    """
    total = 0
    i_cmd = np.zeros(4)
    in_force = np.zeros(4)
    cmd = np.zeros(4)
    fd = np.zeros(4)
    body = np.empty(4)
    wheel = np.empty(4)
    prev_body = np.zeros(4)
    acc = np.empty(4)
    scratch = np.empty(currents.shape[0])
    buf = np.empty((5, x.shape[0]))
    lw = np.empty((9, 4))
    for k in range(n + 1):
        for c in range(4):  # Plant.sensors()
            body[c] = aux[c, _A_VS]
            wheel[c] = x[10 + c]
        control_step(  # ideal sensing: nothing measures the acceleration (measured False)
            law,
            g,
            k == 0,
            body,
            wheel,
            prev_body,
            False,
            acc,
            v_grid,
            force_table,
            currents,
            scratch,
            cmd,
            fd,
            acc,
        )
        for c in range(4):
            desired[k, c] = fd[c]
        if k == n:
            break
        for c in range(4):
            i_cmd[c] = in_force[c] if delay else cmd[c]
        ns = n_sub
        if thresholds.shape[0] > 0:
            top = 0.0
            for c in range(4):
                top = max(top, x[14 + c], i_cmd[c])
                if x.shape[0] > _X_FIELD:  # the field current the damper sees (0 without field_lag)
                    top = max(top, x[_X_FIELD + c])
            j = 0
            while j < thresholds.shape[0] and top > thresholds[j]:
                j += 1
            ns = n_sub + j
        total += ns
        _advance(
            x,
            k * period,
            period,
            ns,
            i_cmd,
            p,
            road_s,
            road_z,
            road_n,
            offset,
            speed,
            mr,
            kind,
            dx,
            buf,
            aux,
            thresholds.shape[0] > 0,
            lag,
            lw,
        )
        for c in range(4):
            in_force[c] = cmd[c]
        _fill_outputs((k + 1) * period, x, dx, aux, i_cmd, trace[k + 1])
    return total


@functools.cache
def _paper_closed_loop():
    """:func:`_closed_loop` with the plant's ``_VEHICLE_PARTS`` False: the paper path, as
    ``plant.vehicle.paper_kernels`` (made and compiled at first use)."""
    return specialise(_closed_loop, _VEHICLE_PARTS=False)[0]


# --- the run ---------------------------------------------------------------------------------


def substep_thresholds(
    damper: MRDamper,
    params: VehicleParams = PAPER_PARAMS,
    *,
    model: ModelConfig | str | None = None,
    period_s: float = CONTROL_PERIOD_S,
    n_min: int = FAST_MIN_SUBSTEPS,
    n_max: int = DEFAULT_SUBSTEPS,
    limit: float | None = None,
    dynamics_limit: float | None = None,
    force_lag_exact: bool = False,
) -> np.ndarray:
    """Coil currents (A) up to which ``n_min``, ``n_min + 1``, ... ``n_max - 1`` sub-steps suffice.

    The stiff part of the quasi-static damper is its yield force near zero velocity (its tanh
    regularisation): a slope ``k_d(I) = dF/dv`` at ``v = 0`` between a wheel and the body
    gives the eigenvalue ``lambda = k_d (1/m_u + 1/m_s + r^2/I_xx + q^2/I_yy)`` (the stiffest
    corner), and ``n`` sub-steps suffice while ``(T / n) lambda <= limit``
    (default :data:`FAST_STIFFNESS_LIMIT`). ``k_d`` grows with
    the current (the yield-stress table is non-decreasing), so each count holds up to a current.
    With ``thermal`` the slope is the one at the coldest temperature a run reaches (the ambient or
    the starting one, whichever is lower).

    ``model``'s damper dynamics (:func:`dynamics_rates`) add their own fast modes, which must keep
    ``(T / n) lambda <= dynamics_limit`` (default :data:`FAST_DYNAMICS_LIMIT`): the field lag's
    ``1 / (G L(I))``; with ``hysteresis`` the force lag replaces the yield slope (the fluid
    column's stiffness ``k_f`` in series caps it): ``1 / tau_min`` and ``sqrt(k_f / m)``. A count
    that holds not even at 0 A is -1 (every period takes more).
    """
    limit = FAST_STIFFNESS_LIMIT if limit is None else float(limit)
    dynamics_limit = FAST_DYNAMICS_LIMIT if dynamics_limit is None else float(dynamics_limit)
    used = get_model(model)
    grid = np.linspace(0.0, damper.max_current_a, CURRENT_GRID_POINTS)
    params = model_params(params, used)
    inv_mass = np.max(
        1.0 / np.asarray(params.mu_kg, dtype=float)
        + 1.0 / params.body_mass_kg
        + np.asarray(params.roll_arm_m, dtype=float) ** 2 / params.ixx_kgm2
        + np.asarray(params.pitch_arm_m, dtype=float) ** 2 / params.iyy_kgm2
    )
    rates = dynamics_rates(damper, used, grid, inv_mass, relaxation=not force_lag_exact)
    lam = np.maximum(rates / dynamics_limit, _yield_slope(damper, used, grid) * inv_mass / limit)
    lam = np.maximum.accumulate(lam)
    out = []
    for n_sub in range(n_min, n_max):
        ok = (period_s / n_sub) * lam <= 1.0
        out.append(grid[ok][-1] if ok[0] else -1.0)  # -1: not even at 0 A
    return np.array(out, dtype=float)


def _yield_slope(damper: MRDamper, model: ModelConfig, grid: np.ndarray) -> np.ndarray:
    """The quasi-static damper's slope dF/dv at zero velocity (N s/m) at the currents ``grid``."""
    dv = SLOPE_DV_MPS
    th = model.thermal
    if th is None or not model.damper_dynamics:
        return (damper.force(dv, grid) - damper.force(-dv, grid)) / (2.0 * dv)
    sv, sy = fluid_scales(
        min(th.ambient_c, th.initial_c),
        th.viscosity_tempco_per_k,
        th.carrier_expansion_per_k,
        damper.design.fluid.iron_volume_fraction,
        damper.design.fluid.yield_phi_exponent,
        th.fluid_reference_c,
    )
    out = np.empty(grid.size)
    _slopes(
        np.ascontiguousarray(grid, dtype=float),
        np.ascontiguousarray(damper.kernel_params, dtype=float),
        sv,
        sy,
        out,
    )
    return out


@cached_kernel
def _slopes(grid, mr, sv, sy, out):
    for j in range(grid.size):
        out[j] = mr_damper_force_slope(0.0, grid[j], mr, sv, sy)[1]


def dynamics_rates(
    damper: MRDamper,
    model: ModelConfig | str | None,
    grid: np.ndarray,
    inv_mass: float,
    *,
    relaxation: bool = True,
) -> np.ndarray:
    """The largest rate (1/s) of the damper dynamics' fast modes at the currents ``grid``.

    Field lag: ``1 / (G L(I))`` (``G`` the eddy currents' ``tau_e / L``, ``L`` the coil's
    incremental inductance). Force lag: ``dF/dt = (F_qs - F) / tau``, ``tau = max(k_d / k_f,
    tau_min)``: a relaxation at ``1 / tau <= 1 / tau_min`` and, where ``k_d`` is large, the
    fluid column's spring ``k_f`` on the masses, ``sqrt(k_f inv_mass)``. Without dynamics: 0.
    """
    used = get_model(model)
    rates = np.zeros(grid.shape)
    if used.field_lag is not None:
        ld = damper.incremental_inductance_h(grid)
        rates = np.maximum(rates, 1.0 / (used.field_lag.seconds_per_henry(damper.design) * ld))
    if used.hysteresis is not None:
        kf = used.hysteresis.stiffness_npm(damper.design)
        force_lag = math.sqrt(kf * inv_mass)
        if relaxation:
            force_lag = max(force_lag, 1.0 / used.hysteresis.min_time_constant_s)
        rates = np.maximum(rates, force_lag)
    return rates


def _substeps(n_substeps) -> tuple[int, bool]:
    if n_substeps == FAST:
        return FAST_MIN_SUBSTEPS, True
    if isinstance(n_substeps, bool) or not isinstance(n_substeps, (int, np.integer)) or n_substeps < 1:
        raise ValueError(f"n_substeps: must be an integer >= 1 or {FAST!r}, got {n_substeps!r}")
    return int(n_substeps), False


def run_compiled(
    scenario: Scenario,
    controller,
    *,
    damper: MRDamper | None = None,
    model: ModelConfig | str | None = None,
    n_substeps: int | str = DEFAULT_SUBSTEPS,
    params: VehicleParams = PAPER_PARAMS,
    command_delay_ticks: int = COMMAND_DELAY_TICKS,
) -> RunResult:
    """``run_mil(scenario, controller, ...)`` in one compiled call; the same :class:`RunResult`.

    ``controller`` is a controller object of a supported class (:func:`supports`) or one of
    :data:`CONTROLLER_NAMES`, built on the characteristic curves of the plant's damper
    (``damper``, else the model's). ``n_substeps`` is a fixed count (the default,
    :data:`~plant.vehicle.DEFAULT_SUBSTEPS`, equals ``run_mil`` bit for bit) or
    :data:`FAST` (``"fast"``: for the laws of :data:`FAST_LAWS` and the passive car
    :data:`FAST_MIN_SUBSTEPS` sub-steps and more in the periods where the damper or its
    dynamics are stiff, :func:`substep_thresholds`; for the other laws the default). The other arguments are
    ``run_mil``'s. The controller object is reset, not stepped: its own state afterwards
    (``last_desired_force_n``, ADD's last velocity) is that of ``reset()``; the run's desired
    forces are in the result. Raises :class:`UnsupportedController` for any other controller.
    """
    return run_compiled_counted(
        scenario,
        controller,
        damper=damper,
        model=model,
        n_substeps=n_substeps,
        params=params,
        command_delay_ticks=command_delay_ticks,
    )[0]


def run_compiled_counted(
    scenario: Scenario,
    controller,
    *,
    damper: MRDamper | None = None,
    model: ModelConfig | str | None = None,
    n_substeps: int | str = DEFAULT_SUBSTEPS,
    params: VehicleParams = PAPER_PARAMS,
    command_delay_ticks: int = COMMAND_DELAY_TICKS,
) -> tuple[RunResult, int]:
    """:func:`run_compiled` and the number of RK4 sub-steps the plant took over the run (under
    ``"fast"``: ``DEFAULT_SUBSTEPS`` per period for a law outside :data:`FAST_LAWS`)."""
    if command_delay_ticks not in (0, 1):
        raise ValueError(f"command_delay_ticks: must be 0 or 1, got {command_delay_ticks}")
    n_sub, adaptive = _substeps(n_substeps)
    if isinstance(controller, str):
        if controller not in CONTROLLER_NAMES:
            raise ValueError(f"controller: {controller!r} is not one of {', '.join(CONTROLLER_NAMES)}")
        semi_active = controller != "passive"
    else:
        _law_of(controller)  # refuses an unsupported one before any work
        semi_active = bool(controller.semi_active)
    plant = make_plant(scenario, semi_active, params=params, damper=damper, n_substeps=n_sub, model=model)
    if isinstance(controller, str):
        controller = make_controller(controller, plant.damper)
    law = _law_of(controller)
    used = get_model(scenario.model if model is None else model)
    n = int(round(scenario.duration_s / CONTROL_PERIOD_S))
    trace = np.empty((n + 1, N_OUTPUTS))
    desired = np.zeros((n + 1, 4))
    controller.reset()
    plant.sample(trace[0])
    if law is None:  # the passive car: constant zero command, as run_mil
        trace[1:] = plant.run_open_loop(n)
        result = RunResult(scenario.name, controller.name, CONTROL_PERIOD_S, trace, desired, used)
        return result, n * n_sub
    if adaptive and law.code not in FAST_LAWS:  # not validated fast: the default sub-steps
        n_sub, adaptive = DEFAULT_SUBSTEPS, False
    p, road_s, road_z, road_n, offset, speed, mr, kind = plant._model
    lag = (
        adaptive
        and law.code in FORCE_LAG_EXACT_LAWS
        and used.damper_dynamics
        and used.hysteresis is not None
        and int(kind) == DAMPER_MR
    )
    thresholds = (
        substep_thresholds(plant.damper, plant.params, model=used, force_lag_exact=lag)
        if adaptive
        else np.zeros(0)
    )
    m = controller.damper_map
    loop = _closed_loop if uses_vehicle_parts(p, kind) else _paper_closed_loop()
    total = loop(
        plant.x,
        plant._dx,
        plant._aux,
        n,
        plant.period_s,
        n_sub,
        thresholds,
        lag,
        int(command_delay_ticks),
        p,
        road_s,
        road_z,
        road_n,
        offset,
        float(speed),
        np.array(mr, dtype=float),  # a writable copy: one kernel signature whatever the damper's flags
        int(kind),
        law.code,
        law.gains,
        np.array(m.velocity_mps, dtype=float),
        np.array(m.force_n, dtype=float),
        np.array(m.current_a, dtype=float),
        trace,
        desired,
    )
    return RunResult(scenario.name, controller.name, CONTROL_PERIOD_S, trace, desired, used), int(total)


def run_auto(scenario: Scenario, controller, **kwargs) -> RunResult:
    """:func:`run_compiled` when it :func:`supports` ``controller``, else :func:`~hil.sim.mil.run_mil`.

    ``kwargs`` are :func:`run_compiled`'s; ``n_substeps="fast"`` falls back to the default
    sub-steps for a controller only ``run_mil`` runs (a controller name must be compiled).
    """
    return run_auto_counted(scenario, controller, **kwargs)[0]


def run_auto_counted(scenario: Scenario, controller, **kwargs) -> tuple[RunResult, int]:
    """:func:`run_auto` and the RK4 sub-steps the plant took over the run: the compiled loop's
    own count (:func:`run_compiled_counted`), or ``run_mil``'s fixed count times the periods."""
    if supports(controller):
        return run_compiled_counted(scenario, controller, **kwargs)
    if isinstance(controller, str):
        raise ValueError(f"controller: {controller!r} is not one of {', '.join(CONTROLLER_NAMES)}")
    if kwargs.get("n_substeps", DEFAULT_SUBSTEPS) == FAST:
        kwargs["n_substeps"] = DEFAULT_SUBSTEPS
    run = run_mil(scenario, controller, **kwargs)
    return run, int(kwargs.get("n_substeps", DEFAULT_SUBSTEPS)) * (run.trace.shape[0] - 1)
