"""The 7-DOF full-car plant (paper eqs 1-27) and its fixed-step integrator, one control period per call.

State vector ``x`` (18 values, SI units, from static equilibrium)::

    x[0:3]    Zb, theta, alpha            body heave (m), roll (rad), pitch (rad)
    x[3:7]    Zu_FL .. Zu_RR              wheel displacements (m)
    x[7:10]   dZb, dtheta, dalpha         body rates (m/s, rad/s, rad/s)
    x[10:14]  dZu_FL .. dZu_RR            wheel velocities (m/s)
    x[14:18]  i_FL .. i_RR                damper coil currents (A)

and, for an MR damper with dynamics of its own (``ModelConfig.damper_dynamics``, 30 values)::

    x[18:22]  effective field currents (A)        ``field_lag``
    x[22:26]  damper forces (N)                   ``hysteresis``
    x[26:30]  damper temperatures above ambient   ``thermal`` (K)

The damper coil current follows its command through a first-order lag
``di/dt = (i_cmd - i) / tau``; the command is held over the period (zero-order hold),
clipped to ``0 .. MAX_CURRENT_A``. With the OE damper the currents are carried but
unused.

The model (:mod:`plant.models`) switches on the parts of a car that could exist: with
``lift_off`` the dynamic tyre force is bounded below by minus the static corner load; with
``envelope`` the road is the effective road of a rigid disc (:mod:`plant.tyre`); with
``stops`` a jounce bumper and a rebound stop add ``F = k1 d + k3 d^3`` beyond their
clearances to the suspension force; with ``coil`` (MR damper only) the current obeys the
coil's circuit ``L(i) di/dt = u - R i`` with the driver's voltage
``u = clamp(R i + L(i) (i_cmd - i) / tau, -V, V)``: inside the supply voltage ``V`` the
same first-order response as the lag, outside it the rise is limited by ``V / L`` and the
steady current by ``V / R``. With ``load_transfer`` the driver's ``ax`` / ``ay``
(``Plant(..., driver=)``) act on the sprung mass through its CG height, the roll centres and
the anti-dive / anti-squat geometry, the links' share pushing the wheels down; with
``anti_roll_bars`` a bar per axle pushes each corner by its rate times the travel difference
across the axle; with ``tyre_damping`` the tyre force adds ``c (dZr/dt - dZu/dt)``, the
road's velocity from its slope over the contact length (docs/model.md, "The driver and the
load transfer").
With ``field_lag`` the damper's field follows the coil current
through the eddy currents' lag, with ``hysteresis`` its force lags the quasi-static
characteristic through the fluid's compliance, with ``thermal`` each damper has a
temperature that sets its coil's resistance and its fluid's viscosity and yield stress; with
``oe_digressive`` the passive car's OE damper is :mod:`plant.oe_reference`'s curve; the
stops' damping (``EndStops``) makes them absorb energy. ``paper`` (every switch off)
computes exactly what it always has.

Time stepping: classical fourth-order Runge-Kutta with ``n_substeps`` equal sub-steps
per control period (default :data:`DEFAULT_SUBSTEPS`, chosen by the convergence test
in ``tests/test_vehicle.py``). The road is evaluated at every stage time, so a bump
edge that falls on a sub-step boundary is integrated with full order.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
from numba.core.dispatcher import Dispatcher

from plant.driver import DriverInputs
from plant.kernel_cache import cached_kernel, specialise
from plant.models import PAPER, LoadTransfer, ModelConfig, get_model
from plant.mr_damper import MAX_CURRENT_A, MRDamper, mr_damper_force, mr_damper_force_slope
from plant.oe_reference import kernel_force as oe_kernel_force
from plant.oe_reference import kernel_table as oe_kernel_table
from plant.params import CORNERS, GRAVITY_MPS2, PAPER_PARAMS, VehicleParams
from plant.road import CORNER_TRACK, Road, profile_height
from plant.tyre import enveloped_road

CONTROL_PERIOD_S = 0.001
DEFAULT_SUBSTEPS = 8
N_STATES = 18
#: States of a plant whose MR damper has dynamics of its own (``ModelConfig.damper_dynamics``):
#: ``x[18:22]`` effective field currents (A), ``x[22:26]`` damper forces (N), ``x[26:30]``
#: damper temperatures above ambient (K).
N_STATES_DAMPER = 30
_X_FIELD, _X_FORCE, _X_TEMP = 18, 22, 26
#: Road positions are read this far (m) after the stage time at the start and middle of a
#: sub-step and this far before it at the end, so a road edge that falls on a sub-step
#: boundary (every edge of the built-in scenarios falls on a 1 ms tick) is met exactly
#: there in spite of floating-point rounding of ``speed * t - offset``, and each sub-step
#: sees a smooth input: RK4 keeps its full order across the edges.
EDGE_TOLERANCE_M = 1e-9

DAMPER_OE = 0
DAMPER_MR = 1
DAMPER_OE_DIGRESSIVE = 2  # the passive car on plant.oe_reference's curve (``mr`` holds its table)

# Layout of the packed vehicle-parameter vector used by the kernel.
_P_MS, _P_IXX, _P_IYY, _P_LIFT, _P_TAU, _P_IMAX = range(6)
_P_KS = 6
_P_CS = 10
_P_KT = 14
_P_MU = 18
_P_ROLL = 22
_P_PITCH = 26
_P_STATIC = 30
# the `vehicle` parts (plant.models): end stops (flag, jounce clearance, k1, k3, rebound ...)
_P_STOPS, _P_JC, _P_JK1, _P_JK3, _P_RC, _P_RK1, _P_RK3 = range(34, 41)
# the inductive coil (flag, resistance, supply voltage, step and length of the L(i) table)
_P_COIL, _P_RES, _P_VSUP, _P_LSTEP, _P_LN = range(41, 46)
# the driver (period of its table, 0 without one; the table of DriverInputs.kernel_table(), rows
# distance, ax, ay, follows the inductance table), the tyre damping's base length, the load
# transfer (moments on the body per ax / ay, the roll gravity stiffness, the link coefficients per
# axle: lateral, braking, traction; 0 moment: off), the anti-roll bars (wheel rate per axle, 0:
# none) and the tyre damping coefficient (0: none): plant.models.LoadTransfer, AntiRollBars,
# TyreDamping
(
    _P_DPER,
    _P_CTL,
    _P_LT_MY,
    _P_LT_MX,
    _P_LT_KG,
    _P_LT_YF,
    _P_LT_YR,
    _P_LT_BF,
    _P_LT_BR,
    _P_LT_TF,
    _P_LT_TR,
    _P_ARBF,
    _P_ARBR,
    _P_CT,
) = range(46, 60)
# the MR damper's dynamics: field lag (flag, tau_e / L), force lag (flag, fluid stiffness,
# floor of the lag), thermal (flag, ambient, C, G, copper tempco, coil and fluid reference
# temperatures, viscosity tempco, carrier expansion, iron fraction, tau_y's phi exponent),
# the stops' damping (jounce and rebound cmax, depth), any dynamics (flag)
_P_FLAG_FIELD, _P_EDDY = 60, 61
_P_FLAG_FORCE, _P_KFLUID, _P_LAGMIN = 62, 63, 64
_P_FLAG_TEMP, _P_TAMB, _P_CTH, _P_GTH, _P_ALPHA, _P_TCOIL, _P_TFLUID = range(65, 72)
_P_VISCB, _P_EXPN, _P_PHI, _P_PHIEXP = range(72, 76)
_P_JC_MAX, _P_RC_MAX, _P_C_DEPTH = range(76, 79)
_P_DYN = 79
_P_LTAB = 80  # the incremental inductance table, H, at currents 0, step, 2 step, ...
_P_LEN = _P_LTAB  # without a table

# Per-corner auxiliary quantities filled by the derivative function (aux[c, k]).
_A_ZS, _A_VS, _A_VD, _A_FD, _A_FT, _A_ZR, _A_FSTOP, _A_U, _A_LAG = range(9)
_A_LEN = 9

#: Columns of one output sample (name, unit). Per-corner columns end in _FL.._RR.
BODY_COLUMNS = (
    ("t", "s"),
    ("heave", "m"),
    ("roll", "rad"),
    ("pitch", "rad"),
    ("heave_rate", "m/s"),
    ("roll_rate", "rad/s"),
    ("pitch_rate", "rad/s"),
    ("body_accel", "m/s^2"),
    ("roll_accel", "rad/s^2"),
    ("pitch_accel", "rad/s^2"),
)
CORNER_QUANTITIES = (
    ("body_vel", "m/s"),
    ("wheel_vel", "m/s"),
    ("body_disp", "m"),
    ("wheel_disp", "m"),
    ("susp_travel", "m"),
    ("damper_vel", "m/s"),
    ("damper_force", "N"),
    ("current", "A"),
    ("current_cmd", "A"),
    ("tyre_force", "N"),
    ("road", "m"),
)
OUTPUT_COLUMNS = BODY_COLUMNS + tuple((f"{q}_{c}", unit) for q, unit in CORNER_QUANTITIES for c in CORNERS)
COLUMN_INDEX = {name: k for k, (name, _unit) in enumerate(OUTPUT_COLUMNS)}
N_OUTPUTS = len(OUTPUT_COLUMNS)
_CORNER_BASE = len(BODY_COLUMNS)


def _coil_table(damper: MRDamper) -> tuple[float, np.ndarray]:
    """Current step (A) and incremental inductance (H) of the damper's coil on a uniform grid."""
    grid = damper.circuit.current_a
    step = float(grid[1] - grid[0])
    if not np.allclose(np.diff(grid), step, rtol=1e-9, atol=0.0):
        raise ValueError("the damper's magnetic circuit must be solved on a uniform current grid")
    return step, damper.incremental_inductance_table_h


def model_params(params: VehicleParams, model: ModelConfig) -> VehicleParams:
    """``params`` as ``model`` runs them: its roll inertia in place of theirs where it has one."""
    if model.roll_inertia_kgm2 is None:
        return params
    return params.replace(ixx_kgm2=model.roll_inertia_kgm2)


def pack_params(
    params: VehicleParams,
    damper: MRDamper | None,
    model: ModelConfig = PAPER,
    driver: DriverInputs | None = None,
    *,
    speed_mps: float | None = None,
    period_s: float = CONTROL_PERIOD_S,
) -> np.ndarray:
    """The kernel's parameter vector (layout ``_P_*``; the coil's L(i) table appended for ``coil``,
    the driver's :meth:`~plant.driver.DriverInputs.kernel_table` after it, row by row).

    ``speed_mps`` and ``period_s`` set the tyre damping's window
    (:func:`tyre_damping_half_window_s`; speed ``None``: the driver's mean speed, without a
    driver one period)."""
    params = model_params(params, model)
    coil = model.coil if damper is not None else None  # the OE damper has no coil
    field = model.field_lag if damper is not None else None
    table = _coil_table(damper) if (coil is not None or field is not None) else (0.0, np.zeros(0))
    drive = driver.kernel_table().ravel() if driver is not None else np.zeros(0)
    p = np.zeros(_P_LEN + table[1].size + drive.size)
    p[_P_MS] = params.body_mass_kg
    p[_P_IXX] = params.ixx_kgm2
    p[_P_IYY] = params.iyy_kgm2
    p[_P_LIFT] = 1.0 if (params.tyre_lift_off or model.lift_off) else 0.0
    p[_P_TAU] = damper.coil_time_constant_s if damper is not None else 1.0
    if coil is not None and coil.loop_time_constant_s is not None:
        p[_P_TAU] = coil.loop_time_constant_s
    p[_P_IMAX] = damper.max_current_a if damper is not None else MAX_CURRENT_A
    p[_P_KS : _P_KS + 4] = params.ks_npm
    p[_P_CS : _P_CS + 4] = params.cs_nspm
    p[_P_KT : _P_KT + 4] = params.kt_npm
    p[_P_MU : _P_MU + 4] = params.mu_kg
    p[_P_ROLL : _P_ROLL + 4] = params.roll_arm_m
    p[_P_PITCH : _P_PITCH + 4] = params.pitch_arm_m
    p[_P_STATIC : _P_STATIC + 4] = params.static_corner_load_n
    if model.stops is not None:
        st = model.stops
        p[_P_STOPS] = 1.0
        p[_P_JC], p[_P_JK1], p[_P_JK3] = st.jounce_clearance_m, st.jounce_k1_npm, st.jounce_k3_npm3
        p[_P_RC], p[_P_RK1], p[_P_RK3] = st.rebound_clearance_m, st.rebound_k1_npm, st.rebound_k3_npm3
        p[_P_JC_MAX], p[_P_RC_MAX] = st.jounce_damping_nspm, st.rebound_damping_nspm
        p[_P_C_DEPTH] = st.damping_depth_m
    if coil is not None:
        p[_P_COIL] = 1.0
        p[_P_RES] = damper.coil_resistance_ohm
        p[_P_VSUP] = coil.supply_v
    if table[1].size:
        p[_P_LSTEP] = table[0]
        p[_P_LN] = table[1].size
        p[_P_LTAB : _P_LTAB + table[1].size] = table[1]
    if driver is not None:
        p[_P_DPER] = driver.period_s
        p[_P_LTAB + table[1].size :] = drive
    if model.load_transfer is not None:
        p[_P_LT_MY : _P_LT_TR + 1] = load_transfer_coefficients(params, model.load_transfer)
    if model.anti_roll_bars is not None:
        bars = model.anti_roll_bars
        p[_P_ARBF] = bars.front_nm_per_rad / params.track_m**2
        p[_P_ARBR] = bars.rear_nm_per_rad / params.track_m**2
    if model.tyre_damping is not None:
        p[_P_CT] = model.tyre_damping.coefficient_nspm
        if speed_mps is None:
            speed_mps = float(np.mean(driver.speed_mps)) if driver is not None else math.inf
        p[_P_CTL] = tyre_damping_half_window_s(model.tyre_damping.contact_length_m, speed_mps, period_s)
    if damper is not None and model.damper_dynamics:
        p[_P_DYN] = 1.0
        if field is not None:
            p[_P_FLAG_FIELD] = 1.0
            p[_P_EDDY] = field.seconds_per_henry(damper.design)
        if model.hysteresis is not None:
            p[_P_FLAG_FORCE] = 1.0
            p[_P_KFLUID] = model.hysteresis.stiffness_npm(damper.design)
            p[_P_LAGMIN] = model.hysteresis.min_time_constant_s
        th = model.thermal
        if th is not None:
            p[_P_FLAG_TEMP] = 1.0
            p[_P_RES] = damper.coil_resistance_ohm
            p[_P_TAMB], p[_P_CTH], p[_P_GTH] = th.ambient_c, th.heat_capacity_j_per_k, th.conductance_w_per_k
            p[_P_ALPHA], p[_P_TCOIL], p[_P_TFLUID] = (
                th.coil_tempco_per_k,
                th.coil_reference_c,
                th.fluid_reference_c,
            )
            p[_P_VISCB], p[_P_EXPN] = th.viscosity_tempco_per_k, th.carrier_expansion_per_k
            p[_P_PHI] = damper.design.fluid.iron_volume_fraction
            p[_P_PHIEXP] = damper.design.fluid.yield_phi_exponent
    return p


def tyre_damping_half_window_s(contact_length_m: float, speed_mps: float, period_s: float) -> float:
    """Half the time window (s) over which the tyre damper averages the road's velocity: the time
    the wheel takes to cover half the contact length at ``speed_mps``, in whole periods (at least
    one), so that a road edge the wheel meets on a tick leaves and enters the window on ticks
    too (the integrator then meets each step of the averaged velocity at a sub-step boundary)."""
    if not speed_mps > 0.0:
        return period_s
    return max(1, round(contact_length_m / (2.0 * speed_mps * period_s))) * period_s


def load_transfer_coefficients(params: VehicleParams, lt: LoadTransfer) -> np.ndarray:
    """The kernel's load-transfer coefficients ``_P_LT_MY .. _P_LT_TR`` (docs/model.md, "Load transfer").

    Per unit ``ay`` / ``ax`` (m/s^2): the moments on the body of the planar inertia at the ground
    (roll ``+``, pitch ``-``: ``m_s h + 4 m_u h_u``), the roll gravity stiffness ``m_s g h1``, and
    per axle the link force at each corner (N per m/s^2: lateral on the right corner, longitudinal
    on each corner under braking and under traction), up on the body and down on the wheel.
    """
    ms = params.body_mass_kg
    mu = float(np.mean(params.mu_kg))
    t = params.track_m
    wb = params.wheelbase_m
    h = lt.cg_height_m
    hu = lt.wheel_centre_m
    h1 = h - lt.roll_axis_height_m
    wheels = 4.0 * mu * hu
    lateral = [(0.5 * ms * hc + 2.0 * mu * hu) / t for hc in (lt.roll_centre_front_m, lt.roll_centre_rear_m)]

    # a braking car (ax < 0) moves load forward: -ms ax h / wb on the front axle from the sprung
    # mass, -4 mu ax hu / wb from the wheels; the links carry the fraction `anti` of the sprung part
    def longitudinal(anti_front, anti_rear):
        front = -(anti_front * 0.5 * ms * h + 2.0 * mu * hu) / wb
        rear = (anti_rear * 0.5 * ms * h + 2.0 * mu * hu) / wb
        return front, rear

    brake = longitudinal(lt.anti_dive_front, lt.anti_lift_rear)
    squat = lt.anti_squat_driven
    traction = longitudinal(squat, 0.0) if lt.driven_axle == "front" else longitudinal(0.0, squat)
    return np.array(
        [ms * h + wheels, -(ms * h + wheels), ms * GRAVITY_MPS2 * h1, *lateral, *brake, *traction],
        dtype=float,
    )


def n_states(damper: MRDamper | None, model: ModelConfig = PAPER) -> int:
    """Length of the plant's state vector: :data:`N_STATES`, or :data:`N_STATES_DAMPER` for an MR
    damper with dynamics of its own (``model.damper_dynamics``)."""
    return N_STATES_DAMPER if (damper is not None and model.damper_dynamics) else N_STATES


#: The kernels' switch of every part beyond the paper's model: the driver, tyre damping, the MR
#: damper's dynamics, the OE damper's curve, end stops, anti-roll bars, load transfer, lift-off
#: and the coil driver. True here; False in the paper path's copies (:func:`paper_kernels`, by
#: ``plant.kernel_cache.specialise``), where numba compiles those branches out. Each branch
#: still tests its own parameter, so a model that :func:`uses_vehicle_parts` not runs the same
#: arithmetic in both, bit for bit (``tests/test_compiled.py``).
_VEHICLE_PARTS = True
#: The parameters that switch a part on (``> 0``), as ``_derivatives`` tests them.
_PART_FLAGS = (_P_DPER, _P_CT, _P_DYN, _P_STOPS, _P_LT_MY, _P_LIFT, _P_COIL, _P_ARBF, _P_ARBR)


def uses_vehicle_parts(p: np.ndarray, kind: int) -> bool:
    """Whether a packed model switches on any part beyond the paper's (see :data:`_VEHICLE_PARTS`)."""
    return int(kind) == DAMPER_OE_DIGRESSIVE or any(p[f] > 0.0 for f in _PART_FLAGS)


@numba.njit(cache=True, error_model="numpy")
def end_stop_force(travel, rate, jc, jk1, jk3, rc, rk1, rk3, jcmax, rcmax, depth):
    """Force of the end stops on the body (N) at suspension travel ``travel`` (m, compression +)
    moving at ``rate`` (m/s, compression +).

    Beyond the jounce clearance ``jc`` the bumper pushes the body up by
    ``max(0, k1 d + k3 d^3 + STEP(d; 0, depth) cmax dd/dt)``; beyond the rebound clearance
    ``rc`` the rebound stop pulls it down by the same law (MSC Adams' IMPACT function: the
    damping rises from 0 at contact to ``cmax`` at ``depth`` along the cubic STEP, the force
    never pulls). With ``cmax`` 0 the stops are elastic, ``k1 d + k3 d^3``.
    """
    if travel > jc:
        d = travel - jc
        f = d * (jk1 + jk3 * d * d)
        if jcmax > 0.0:
            f += _step(d, depth) * jcmax * rate
            if f < 0.0:
                f = 0.0
        return f
    if travel < -rc:
        d = -travel - rc
        f = d * (rk1 + rk3 * d * d)
        if rcmax > 0.0:
            f -= _step(d, depth) * rcmax * rate
            if f < 0.0:
                f = 0.0
        return -f
    return 0.0


@numba.njit(cache=True, error_model="numpy")
def _step(d, depth):
    """The cubic STEP of MSC Adams from 0 at ``d = 0`` to 1 at ``d = depth``."""
    if d >= depth:
        return 1.0
    u = d / depth
    return u * u * (3.0 - 2.0 * u)


@numba.njit(cache=True, error_model="numpy")
def coil_inductance(current, step, table, start, count):
    """Incremental inductance (H) at ``current``: ``table[start:start+count]`` interpolated linearly."""
    x = abs(current) / step
    k = int(x)
    if k >= count - 1:
        return table[start + count - 1]
    l0 = table[start + k]
    return l0 + (x - k) * (table[start + k + 1] - l0)


@numba.njit(cache=True, error_model="numpy")
def coil_voltage(current, command, resistance, inductance, tau, supply):
    """The driver's output (V): ``R i + L (i_cmd - i) / tau``, limited to ``+-supply``."""
    u = resistance * current + inductance * (command - current) / tau
    if u > supply:
        return supply
    if u < -supply:
        return -supply
    return u


@numba.njit(cache=True, error_model="numpy")
def driver_state(t, p):
    """The driver's table (packed in ``p`` after the inductance table) at time ``t``: the front
    axle's road position (m), the speed (m/s, the slope of the distance over the tick) and the
    accelerations ``ax``, ``ay`` (m/s^2), interpolated linearly between ticks; past the last row
    the last tick's speed and accelerations go on."""
    start = _P_LTAB + int(p[_P_LN])
    rows = (p.shape[0] - start) // 3
    period = p[_P_DPER]
    u = t / period
    k = int(u)
    if k > rows - 2:
        k = rows - 2
    if k < 0:
        k = 0
    f = u - k
    j = start + 3 * k
    d0 = p[j]
    d1 = p[j + 3]
    s = d0 + f * (d1 - d0)
    ax = p[j + 1] + f * (p[j + 4] - p[j + 1])
    ay = p[j + 2] + f * (p[j + 5] - p[j + 2])
    return s, (d1 - d0) / period, ax, ay


@numba.njit(cache=True, error_model="numpy")
def coil_resistance(x, c, p):
    """Corner ``c``'s coil resistance (ohm): ``R_20``, or with ``thermal`` ``R_20 (1 + alpha (T - 20))``."""
    if p[_P_FLAG_TEMP] > 0.0:
        return p[_P_RES] * (1.0 + p[_P_ALPHA] * (p[_P_TAMB] + x[_X_TEMP + c] - p[_P_TCOIL]))
    return p[_P_RES]


@numba.njit(cache=True, error_model="numpy")
def fluid_scales(temperature_c, viscosity_tempco, expansion, phi, phi_exponent, reference_c):
    """(viscosity, yield stress) of the fluid at ``temperature_c`` relative to ``reference_c``.

    Viscosity: Reynolds' law ``exp(-b (T - T_ref))``. Yield stress: ``(phi(T) / phi)^e`` with the
    iron's volume fraction ``phi(T) = phi / (phi + (1 - phi)(1 + beta (T - T_ref)))`` as the
    carrier expands (Carlson's ``tau_y ~ phi^1.5239``).
    """
    dt = temperature_c - reference_c
    phi_t = phi / (phi + (1.0 - phi) * (1.0 + expansion * dt))
    return math.exp(-viscosity_tempco * dt), (phi_t / phi) ** phi_exponent


@cached_kernel(inline="always", error_model="numpy")
def _damper_dynamics(c, vd, x, p, mr, dx, aux):
    """The MR damper's force at corner ``c`` with its own states; fills their rates in ``dx``.

    Field lag: ``di_eff/dt = (i - i_eff) / (G L(i_eff))``. Thermal: the fluid's viscosity and
    yield stress at the damper's temperature. Force lag: ``dF/dt = (F_qs - F) / tau``,
    ``tau = max((dF_qs/dv) / k_f, tau_min)``. Heat: ``C dT/dt = R(T) i^2 + F v - G (T - T_amb)``.
    Each part off: its state is left alone (rate 0) and the part's input passes through.
    """
    i = x[14 + c]
    i_eff = i
    if p[_P_FLAG_FIELD] > 0.0:
        i_eff = x[_X_FIELD + c]
        ld = coil_inductance(i_eff, p[_P_LSTEP], p, _P_LTAB, int(p[_P_LN]))
        dx[_X_FIELD + c] = (i - i_eff) / (p[_P_EDDY] * ld)
    else:
        dx[_X_FIELD + c] = 0.0
    sv = 1.0
    sy = 1.0
    if p[_P_FLAG_TEMP] > 0.0:
        sv, sy = fluid_scales(
            p[_P_TAMB] + x[_X_TEMP + c], p[_P_VISCB], p[_P_EXPN], p[_P_PHI], p[_P_PHIEXP], p[_P_TFLUID]
        )
    fqs, slope = mr_damper_force_slope(vd, i_eff, mr, sv, sy)
    fd = fqs
    if p[_P_FLAG_FORCE] > 0.0:
        fd = x[_X_FORCE + c]
        lag = slope / p[_P_KFLUID]
        if lag < p[_P_LAGMIN]:
            lag = p[_P_LAGMIN]
        dx[_X_FORCE + c] = (fqs - fd) / lag
        aux[c, _A_LAG] = 1.0 / lag
    else:
        dx[_X_FORCE + c] = 0.0
    if p[_P_FLAG_TEMP] > 0.0:
        heat = coil_resistance(x, c, p) * i * i + fd * vd
        dx[_X_TEMP + c] = (heat - p[_P_GTH] * x[_X_TEMP + c]) / p[_P_CTH]
    else:
        dx[_X_TEMP + c] = 0.0
    return fd


# The kernels that call functions of other files (mr_damper_force, profile_height) are cached
# by their whole call tree (plant.kernel_cache): numba's own cache=True would not see an edit
# there and could load a stale kernel.
@cached_kernel(error_model="numpy")
def _derivatives(t, x, i_cmd, p, road_s, road_z, road_n, offset, speed, mr, kind, dx, aux, bias=0.0):
    """Right-hand side dx/dt of the 7-DOF model at time ``t``; fills ``aux`` per corner.

    ``bias`` (m) shifts the road position: +EDGE_TOLERANCE_M reads the road just after
    ``t``, -EDGE_TOLERANCE_M just before it (see :data:`EDGE_TOLERANCE_M`).
    """
    zb, th, al = x[0], x[1], x[2]
    vzb, vth, val = x[7], x[8], x[9]
    f_heave = 0.0
    m_roll = 0.0
    m_pitch = 0.0
    ax = 0.0
    ay = 0.0
    if _VEHICLE_PARTS and p[_P_DPER] > 0.0:  # the driver's distance, else the constant speed's
        s_front, _v, ax, ay = driver_state(t, p)
        s_front += bias
    else:
        s_front = speed * t + bias
    s_ahead = 0.0
    s_behind = 0.0
    # where the front axle is half the tyre damping's window ahead and behind
    if _VEHICLE_PARTS and p[_P_CT] > 0.0:
        w = p[_P_CTL]
        if _VEHICLE_PARTS and p[_P_DPER] > 0.0:
            s_ahead = driver_state(t + w, p)[0] + bias
            s_behind = driver_state(t - w, p)[0] + bias
        else:
            s_ahead = speed * (t + w) + bias
            s_behind = speed * (t - w) + bias
    for c in range(4):
        r = p[_P_ROLL + c]
        q = p[_P_PITCH + c]
        zs = zb + r * th + q * al  # eqs 1-4
        vs = vzb + r * vth + q * val
        zu = x[3 + c]
        vu = x[10 + c]
        vd = vu - vs
        aux[c, _A_LAG] = 0.0  # the force lag's rate 1 / tau (1/s), set by _damper_dynamics
        if kind == DAMPER_MR:
            if _VEHICLE_PARTS and p[_P_DYN] > 0.0:
                fd = _damper_dynamics(c, vd, x, p, mr, dx, aux)
            else:
                fd = mr_damper_force(vd, x[14 + c], mr)
        elif _VEHICLE_PARTS and kind == DAMPER_OE_DIGRESSIVE:
            fd = oe_kernel_force(vd, mr)
        else:
            fd = p[_P_CS + c] * vd  # eqs 13-16
        fsusp = p[_P_KS + c] * (zu - zs) + fd  # eqs 5-12
        fstop = 0.0
        if _VEHICLE_PARTS and p[_P_STOPS] > 0.0:
            fstop = end_stop_force(
                zu - zs,
                vd,
                p[_P_JC],
                p[_P_JK1],
                p[_P_JK3],
                p[_P_RC],
                p[_P_RK1],
                p[_P_RK3],
                p[_P_JC_MAX],
                p[_P_RC_MAX],
                p[_P_C_DEPTH],
            )
            fsusp += fstop
        kb = p[_P_ARBF] if q < 0.0 else p[_P_ARBR]
        # the anti-roll bar: the travel difference to the corner across the axle
        if _VEHICLE_PARTS and kb > 0.0:
            o = c ^ 1
            zs_o = zb + p[_P_ROLL + o] * th + p[_P_PITCH + o] * al
            fsusp += kb * ((zu - zs) - (x[3 + o] - zs_o))
        # the links' share of the load transfer: up on the body, down on the wheel
        if _VEHICLE_PARTS and p[_P_LT_MY] > 0.0:
            lat = p[_P_LT_YF] if q < 0.0 else p[_P_LT_YR]
            if ax < 0.0:
                lon = p[_P_LT_BF] if q < 0.0 else p[_P_LT_BR]
            else:
                lon = p[_P_LT_TF] if q < 0.0 else p[_P_LT_TR]
            fsusp += (lat * ay if r < 0.0 else -lat * ay) + lon * ax
        trk = CORNER_TRACK[c]
        zr = profile_height(road_s, road_z, trk, road_n[trk], s_front - offset[c])
        ft = p[_P_KT + c] * (zr - zu)  # eqs 17-20
        # tyre damping, the road's velocity averaged over the window 2 w
        if _VEHICLE_PARTS and p[_P_CT] > 0.0:
            ahead = profile_height(road_s, road_z, trk, road_n[trk], s_ahead - offset[c])
            behind = profile_height(road_s, road_z, trk, road_n[trk], s_behind - offset[c])
            ft += p[_P_CT] * ((ahead - behind) / (2.0 * p[_P_CTL]) - vu)
        if _VEHICLE_PARTS and p[_P_LIFT] > 0.0 and ft < -p[_P_STATIC + c]:
            ft = -p[_P_STATIC + c]
        f_heave += fsusp
        m_roll += r * fsusp
        m_pitch += q * fsusp
        dx[3 + c] = vu
        dx[10 + c] = (ft - fsusp) / p[_P_MU + c]  # eqs 24-27
        icmd = i_cmd[c]
        if icmd < 0.0:
            icmd = 0.0
        elif icmd > p[_P_IMAX]:
            icmd = p[_P_IMAX]
        u = 0.0
        if _VEHICLE_PARTS and p[_P_COIL] > 0.0:
            i = x[14 + c]
            res = coil_resistance(x, c, p)
            ld = coil_inductance(i, p[_P_LSTEP], p, _P_LTAB, int(p[_P_LN]))
            u = coil_voltage(i, icmd, res, ld, p[_P_TAU], p[_P_VSUP])
            dx[14 + c] = (u - res * i) / ld
        else:
            dx[14 + c] = (icmd - x[14 + c]) / p[_P_TAU]
        aux[c, _A_ZS] = zs
        aux[c, _A_VS] = vs
        aux[c, _A_VD] = vd
        aux[c, _A_FD] = fd
        aux[c, _A_FT] = ft
        aux[c, _A_ZR] = zr
        aux[c, _A_FSTOP] = fstop
        aux[c, _A_U] = u
    dx[0] = vzb
    dx[1] = vth
    dx[2] = val
    if _VEHICLE_PARTS and p[_P_LT_MY] > 0.0:  # the planar inertia at the ground and the rolled CG
        m_roll += p[_P_LT_MY] * ay + p[_P_LT_KG] * th
        m_pitch += p[_P_LT_MX] * ax
    dx[7] = f_heave / p[_P_MS]  # eq 21
    dx[8] = m_roll / p[_P_IXX]  # eq 22
    dx[9] = m_pitch / p[_P_IYY]  # eq 23


#: The right-hand side once more, to be inlined where it is evaluated in a loop: a call passes
#: ten arrays field by field, which costs more than the arithmetic of a corner (the paper path's
#: kernel is about twice as fast inlined; docs/benchmarks.md, "The right-hand side inlined into
#: the plant's RK4 loop"). The same Python function, so the same source, globals and arithmetic.
_derivatives_inline = numba.njit(inline="always", error_model="numpy")(_derivatives.py_func)


@cached_kernel(inline="always", error_model="numpy")
def _advance_into(
    x, t0, period, n_sub, i_cmd, p, road_s, road_z, road_n, offset, speed, mr, kind, dx, buf, aux
):
    """:func:`_advance` on scratch rows ``buf`` (5, n) and ``aux`` (4, ``_A_LEN``) the caller owns.

    RK4: the ``4 n_sub`` stage evaluations and the one at the period's end are one loop around
    one inlined :func:`_derivatives` (one copy of it in the machine code, not five), each
    evaluation's time, input row, output row and road bias chosen by its stage.
    """
    n = x.shape[0]
    h = period / n_sub
    tol = EDGE_TOLERANCE_M
    k1 = buf[0]
    k2 = buf[1]
    k3 = buf[2]
    k4 = buf[3]
    xt = buf[4]
    last = 4 * n_sub
    for e in range(last + 1):
        stage = e & 3
        t = t0 + (e >> 2) * h  # the sub-step's start; at e == last, the period's end
        if e == last:
            src, out, ts, bias = x, dx, t, tol
        elif stage == 0:
            src, out, ts, bias = x, k1, t, tol
        elif stage == 1:
            src, out, ts, bias = xt, k2, t + 0.5 * h, tol
        elif stage == 2:
            src, out, ts, bias = xt, k3, t + 0.5 * h, tol
        else:
            src, out, ts, bias = xt, k4, t + h, -tol
        _derivatives_inline(
            ts, src, i_cmd, p, road_s, road_z, road_n, offset, speed, mr, kind, out, aux, bias
        )
        if e == last:
            break
        if stage == 0:
            for j in range(n):
                xt[j] = x[j] + 0.5 * h * k1[j]
        elif stage == 1:
            for j in range(n):
                xt[j] = x[j] + 0.5 * h * k2[j]
        elif stage == 2:
            for j in range(n):
                xt[j] = x[j] + h * k3[j]
        else:
            for j in range(n):
                x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@cached_kernel(error_model="numpy")
def _advance(x, t0, period, n_sub, i_cmd, p, road_s, road_z, road_n, offset, speed, mr, kind, dx):
    """Advance ``x`` in place from ``t0`` over one period by ``n_sub`` RK4 sub-steps.

    On return ``dx`` holds the derivative at the end of the period and the returned
    ``aux`` the per-corner quantities there.
    """
    buf = np.empty((5, x.shape[0]))
    aux = np.empty((4, _A_LEN))
    _advance_into(
        x, t0, period, n_sub, i_cmd, p, road_s, road_z, road_n, offset, speed, mr, kind, dx, buf, aux
    )
    return aux


@numba.njit(cache=True, error_model="numpy")
def _fill_outputs(t, x, dx, aux, i_cmd, out):
    out[0] = t
    for j in range(6):
        out[1 + j] = x[j if j < 3 else j + 4]
    out[7] = dx[7]
    out[8] = dx[8]
    out[9] = dx[9]
    b = _CORNER_BASE
    for c in range(4):
        out[b + 0 + c] = aux[c, _A_VS]
        out[b + 4 + c] = x[10 + c]
        out[b + 8 + c] = aux[c, _A_ZS]
        out[b + 12 + c] = x[3 + c]
        out[b + 16 + c] = x[3 + c] - aux[c, _A_ZS]
        out[b + 20 + c] = aux[c, _A_VD]
        out[b + 24 + c] = aux[c, _A_FD]
        out[b + 28 + c] = x[14 + c]
        out[b + 32 + c] = i_cmd[c]
        out[b + 36 + c] = aux[c, _A_FT]
        out[b + 40 + c] = aux[c, _A_ZR]


@cached_kernel(error_model="numpy")
def _run_ticks(
    x, tick0, n_ticks, period, n_sub, i_cmd, p, road_s, road_z, road_n, offset, speed, mr, kind, dx, out
):
    """``n_ticks`` periods with a constant command, one output row per tick into ``out``; the
    scratch rows allocated once, not per period."""
    buf = np.empty((5, x.shape[0]))
    aux = np.empty((4, _A_LEN))
    for k in range(n_ticks):
        t0 = (tick0 + k) * period
        _advance_into(
            x, t0, period, n_sub, i_cmd, p, road_s, road_z, road_n, offset, speed, mr, kind, dx, buf, aux
        )
        _fill_outputs((tick0 + k + 1) * period, x, dx, aux, i_cmd, out[k])
    return aux


class Kernels(NamedTuple):
    """The plant's kernels a :class:`Plant` calls: the general ones, or the paper path's."""

    advance: Dispatcher
    run_ticks: Dispatcher
    derivatives: Dispatcher


@functools.cache
def paper_kernels() -> Kernels:
    """The kernels with :data:`_VEHICLE_PARTS` False: the paper's model and nothing else (made and
    compiled at first use)."""
    return Kernels(*specialise(_advance, _run_ticks, _derivatives, _VEHICLE_PARTS=False))


def kernels_for(p: np.ndarray, kind: int) -> Kernels:
    """The kernels for a packed model: the paper path's where it :func:`uses_vehicle_parts` not."""
    if uses_vehicle_parts(p, kind):
        return Kernels(_advance, _run_ticks, _derivatives)
    return paper_kernels()


@dataclass(frozen=True)
class Sensors:
    """What the paper's controller reads, per corner FL, FR, RL, RR (m/s), and, in production
    sensing, what the car's sensors give at the same tick (``chassis``, a
    :class:`plant.sensors.SensorSample`; ``None`` in ideal sensing) and the body's vertical
    acceleration at each damper measured by the accelerometers (``body_acc_mps2``, m/s^2, up
    positive; ``None`` where nothing measures it: a law needing it then differentiates
    ``body_vel_mps``)."""

    body_vel_mps: np.ndarray
    wheel_vel_mps: np.ndarray
    chassis: object = None
    body_acc_mps2: np.ndarray | None = None


class Plant:
    """The car on its road, advanced one control period per :meth:`step`.

    Parameters
    ----------
    road:
        the road and speed.
    params:
        vehicle parameters (copied by reference; they are immutable).
    damper:
        an :class:`~plant.mr_damper.MRDamper` for the semi-active car, or ``None`` for
        the passive car with the OE dampers (``params.cs_nspm``).
    model:
        the plant model, a :class:`~plant.models.ModelConfig` or its name (``"paper"``,
        the default, or ``"vehicle"``; :data:`plant.models.MODELS`).
    n_substeps:
        RK4 sub-steps per control period.
    period_s:
        the control period, 1 ms by default.
    driver:
        the driver's inputs (:class:`~plant.driver.DriverInputs`, one row per period): the front
        axle's road position is then their ``distance_m`` (``road.speed_mps`` is not used), and
        their ``ax`` / ``ay`` load the car under a model with ``load_transfer``. ``None``: the
        road's constant speed straight ahead.

    Time base: ``tick`` counts periods from 0; ``t_s = tick * period_s``.
    """

    def __init__(
        self,
        road: Road,
        params: VehicleParams = PAPER_PARAMS,
        damper: MRDamper | None = None,
        *,
        model: ModelConfig | str | None = None,
        n_substeps: int = DEFAULT_SUBSTEPS,
        period_s: float = CONTROL_PERIOD_S,
        driver: DriverInputs | None = None,
    ):
        if int(n_substeps) < 1:
            raise ValueError(f"n_substeps: must be >= 1, got {n_substeps}")
        if not period_s > 0:
            raise ValueError(f"period_s: must be > 0, got {period_s}")
        if driver is not None:
            if not isinstance(driver, DriverInputs):
                raise ValueError(f"driver: must be a DriverInputs or None, got {type(driver).__name__}")
            if driver.period_s != float(period_s):
                raise ValueError(
                    f"driver: its period is {driver.period_s} s, the plant's {float(period_s)} s"
                )
        self.road = road
        self.model = get_model(model)
        self.params = model_params(params, self.model)
        """The vehicle parameters as the model runs them (:func:`model_params`)."""
        self.damper = damper
        self.driver = driver
        self.n_substeps = int(n_substeps)
        self.period_s = float(period_s)
        self._p = pack_params(
            params,
            damper,
            self.model,
            driver,
            speed_mps=None if driver is not None else road.speed_mps,
            period_s=period_s,
        )
        env = self.model.envelope
        self.effective_road = road if env is None else enveloped_road(road, env.radius_m, env.grid_m)
        """The road the tyre springs see: ``road`` itself, or its rigid-disc effective road."""
        self._road_s, self._road_z, self._road_n, self._offset = self.effective_road.packed(
            params.wheelbase_m
        )
        self._speed = float(road.speed_mps)
        if damper is None and self.model.oe_digressive:
            self._kind = DAMPER_OE_DIGRESSIVE
            self._mr = np.ascontiguousarray(oe_kernel_table(), dtype=float)
        elif damper is None:
            self._kind = DAMPER_OE
            self._mr = np.zeros(1)
        else:
            self._kind = DAMPER_MR
            self._mr = np.ascontiguousarray(damper.kernel_params, dtype=float)
        # what every kernel call takes after the state and the command, in kernel order
        self._model = (
            self._p,
            self._road_s,
            self._road_z,
            self._road_n,
            self._offset,
            self._speed,
            self._mr,
            self._kind,
        )
        self._kernels = kernels_for(self._p, self._kind)
        self.reset()

    def reset(self) -> None:
        """Back to static equilibrium at tick 0 (the dampers at ``thermal.initial_c``)."""
        self.x = np.zeros(self.n_states)
        self.tick = 0
        self._i_cmd = np.zeros(4)
        self._dx = np.zeros(self.n_states)
        if self.damper is not None and self.model.thermal is not None:
            th = self.model.thermal
            self.x[_X_TEMP : _X_TEMP + 4] = th.initial_c - th.ambient_c
        self._aux = np.zeros((4, _A_LEN))
        self._refresh()

    def _refresh(self) -> None:
        """Recompute derivative and per-corner quantities at the present state."""
        self._aux = np.empty((4, _A_LEN))
        self._kernels.derivatives(
            self.t_s, self.x, self._i_cmd, *self._model, self._dx, self._aux, EDGE_TOLERANCE_M
        )

    @property
    def t_s(self) -> float:
        return self.tick * self.period_s

    @property
    def n_states(self) -> int:
        """Length of :attr:`x`: 18, or 30 with the MR damper's own states (:func:`n_states`)."""
        return n_states(self.damper, self.model)

    @property
    def damper_temperature_c(self) -> np.ndarray:
        """Each damper's temperature (degC) at the present tick; ``None`` without ``thermal``
        on an MR damper."""
        if self.damper is None or self.model.thermal is None:
            return None
        return self.model.thermal.ambient_c + self.x[_X_TEMP : _X_TEMP + 4]

    @property
    def field_current_a(self) -> np.ndarray:
        """Each damper's effective field current (A; the coil current without ``field_lag``)."""
        if self.damper is not None and self.model.field_lag is not None:
            return self.x[_X_FIELD : _X_FIELD + 4].copy()
        return self.x[14:18].copy()

    def coil_current_a(self) -> np.ndarray:
        """Each damper's coil current (A) at the present tick, ``x[14:18]`` (a copy): what the
        damper driver measures and reports (``PLANT_STATUS_CoilCurrent_*``)."""
        return self.x[14:18].copy()

    def _command(self, current_cmd_a) -> np.ndarray:
        i_cmd = np.array(current_cmd_a, dtype=float)
        if i_cmd.shape != (4,):
            raise ValueError(f"current_cmd_a: expected 4 values, got shape {i_cmd.shape}")
        return i_cmd

    def step(self, current_cmd_a) -> None:
        """Hold ``current_cmd_a`` (4 coil currents, A) over one period and advance."""
        self._i_cmd = self._command(current_cmd_a)
        self._aux = self._kernels.advance(
            self.x, self.t_s, self.period_s, self.n_substeps, self._i_cmd, *self._model, self._dx
        )
        self.tick += 1

    def run_open_loop(self, n_ticks: int, current_cmd_a=(0.0, 0.0, 0.0, 0.0)) -> np.ndarray:
        """Advance ``n_ticks`` periods holding one command, in one compiled call.

        Returns the ``(n_ticks, N_OUTPUTS)`` output rows at ticks ``tick+1 .. tick+n``.
        The same arithmetic as calling :meth:`step` ``n_ticks`` times (bit-identical);
        for open-loop runs such as the passive car.
        """
        self._i_cmd = self._command(current_cmd_a)
        out = np.empty((int(n_ticks), N_OUTPUTS))
        self._aux = self._kernels.run_ticks(
            self.x,
            self.tick,
            int(n_ticks),
            self.period_s,
            self.n_substeps,
            self._i_cmd,
            *self._model,
            self._dx,
            out,
        )
        self.tick += int(n_ticks)
        return out

    def sensors(self) -> Sensors:
        """Body and wheel vertical velocity per corner at the present tick."""
        return Sensors(self._aux[:, _A_VS].copy(), self.x[10:14].copy())

    @property
    def state_derivative(self) -> np.ndarray:
        """dx/dt at the present tick (a copy; the derivative ``step`` evaluated at its end).

        ``[7:10]`` are the body's heave, roll and pitch accelerations, which the sensor
        models of :mod:`plant.sensors` read.
        """
        return self._dx.copy()

    @property
    def planar_accel_mps2(self) -> tuple[float, float] | None:
        """The driver's ``(ax, ay)`` (m/s^2) at the present tick; None without a driver."""
        if self.driver is None:
            return None
        _s, _v, ax, ay = driver_state(self.t_s, self._p)
        return ax, ay

    @property
    def stop_force_n(self) -> np.ndarray:
        """End-stop force on the body per corner at the present tick (N; 0 without ``stops``)."""
        return self._aux[:, _A_FSTOP].copy()

    @property
    def coil_voltage_v(self) -> np.ndarray:
        """The coil driver's output voltage per corner at the present tick (V; 0 without ``coil``)."""
        return self._aux[:, _A_U].copy()

    def sample(self, out: np.ndarray | None = None) -> np.ndarray:
        """One output row at the present tick (columns :data:`OUTPUT_COLUMNS`)."""
        if out is None:
            out = np.empty(N_OUTPUTS)
        _fill_outputs(self.t_s, self.x, self._dx, self._aux, self._i_cmd, out)
        return out


# --- what the `vehicle` parts did, from an output trace ------------------------------------
# The trace keeps the paper model's columns (OUTPUT_COLUMNS, 54 of them, for every model);
# the end-stop force and the coil's voltage, power and energy are functions of columns it
# already has, computed by the same kernel functions.


@numba.njit(cache=True, error_model="numpy")
def _stop_forces(travel, rate, jc, jk1, jk3, rc, rk1, rk3, jcmax, rcmax, depth, out):
    for j in range(travel.size):
        out[j] = end_stop_force(travel[j], rate[j], jc, jk1, jk3, rc, rk1, rk3, jcmax, rcmax, depth)


def stop_force_n(travel_m, model: ModelConfig | str | None, rate_mps=0.0) -> np.ndarray:
    """End-stop force on the body (N) at suspension travel(s) ``travel_m`` moving at ``rate_mps``
    (m/s, compression +; broadcast; 0: the elastic part alone): the kernel's law.

    Zero everywhere for a model without ``stops``. For a trace:
    ``stop_force_n(run.corners("susp_travel"), "vehicle", run.corners("damper_vel"))``.
    """
    model = get_model(model)
    travel, rate = np.broadcast_arrays(np.asarray(travel_m, dtype=float), np.asarray(rate_mps, dtype=float))
    out = np.zeros(travel.size)
    if model.stops is not None:
        st = model.stops
        _stop_forces(
            np.ascontiguousarray(travel).ravel(),
            np.ascontiguousarray(rate).ravel(),
            st.jounce_clearance_m,
            st.jounce_k1_npm,
            st.jounce_k3_npm3,
            st.rebound_clearance_m,
            st.rebound_k1_npm,
            st.rebound_k3_npm3,
            st.jounce_damping_nspm,
            st.rebound_damping_nspm,
            st.damping_depth_m,
            out,
        )
    return out.reshape(travel.shape)


@numba.njit(cache=True, error_model="numpy")
def _coil_voltages(current, command, resistance, tau, supply, imax, step, table, out):
    for j in range(current.size):
        icmd = min(max(command[j], 0.0), imax)
        ld = coil_inductance(current[j], step, table, 0, table.size)
        out[j] = coil_voltage(current[j], icmd, resistance[j], ld, tau, supply)


def coil_voltage_v(
    current_a, command_a, damper: MRDamper, model: ModelConfig | str | None, temperature_c=None
) -> np.ndarray:
    """The coil voltage (V) at coil current(s) ``current_a`` with command(s) ``command_a`` in force.

    Under a model with ``coil``: the driver's output, as the kernel computes it. Under
    ``paper`` (the first-order lag): the voltage ``R i + L(i) di/dt`` the lag demands of a
    driver, unlimited. Under a model with ``thermal`` the resistance is the coil's at
    ``temperature_c`` (degC, broadcast), by default the run's starting ``thermal.initial_c``: a
    trace carries no temperatures, so over a run that heats its dampers this default is an
    approximation (pass the temperatures for the kernel's value). Without ``thermal``: 20 degC.
    """
    model = get_model(model)
    i, cmd = np.broadcast_arrays(np.asarray(current_a, dtype=float), np.asarray(command_a, dtype=float))
    resistance = np.full(i.shape, damper.coil_resistance_ohm)
    th = model.thermal
    if th is not None:
        temp = th.initial_c if temperature_c is None else np.asarray(temperature_c, dtype=float)
        resistance = damper.coil_resistance_ohm * (1.0 + th.coil_tempco_per_k * (temp - th.coil_reference_c))
        resistance = np.broadcast_to(resistance, i.shape)
    step, table = _coil_table(damper)
    tau = damper.coil_time_constant_s
    supply = np.inf
    if model.coil is not None:
        supply = model.coil.supply_v
        if model.coil.loop_time_constant_s is not None:
            tau = model.coil.loop_time_constant_s
    out = np.empty(i.size)
    _coil_voltages(
        np.ascontiguousarray(i).ravel(),
        np.ascontiguousarray(cmd).ravel(),
        np.ascontiguousarray(resistance).ravel(),
        tau,
        supply,
        damper.max_current_a,
        step,
        np.ascontiguousarray(table),
        out,
    )
    return out.reshape(i.shape)


@dataclass(frozen=True)
class CoilElectrics:
    """The coils' electrical side over a run, per corner FL, FR, RL, RR."""

    voltage_v: np.ndarray
    """(n + 1, 4) driver voltage at each output row (with the command of the period ending there)."""
    power_w: np.ndarray
    """(n + 1, 4) electrical power into the coil, ``u i`` (negative: energy returned to the supply)."""
    energy_j: np.ndarray
    """(4,) energy drawn over the run, the integral of ``u i`` (trapezoidal per period)."""
    peak_power_w: np.ndarray
    """(4,) largest power drawn."""
    mean_power_w: np.ndarray
    """(4,) energy over the run's duration."""


def coil_electrics(
    trace: np.ndarray, damper: MRDamper, model: ModelConfig | str | None, period_s: float = CONTROL_PERIOD_S
) -> CoilElectrics:
    """Voltage, power and energy of each damper coil from an output trace (rows = ticks 0..n).

    Row ``k + 1`` holds the command in force over period ``k``; the energy of that period
    is the trapezoid of ``u i`` between its start (current of row ``k``) and its end
    (row ``k + 1``), both with that command.
    """
    ki = COLUMN_INDEX["current_FL"]
    kc = COLUMN_INDEX["current_cmd_FL"]
    current = trace[:, ki : ki + 4]
    command = trace[:, kc : kc + 4]
    voltage = coil_voltage_v(current, command, damper, model)
    power = voltage * current
    if trace.shape[0] > 1:
        start = coil_voltage_v(current[:-1], command[1:], damper, model) * current[:-1]
        energy = 0.5 * period_s * np.sum(start + power[1:], axis=0)
    else:
        energy = np.zeros(4)
    duration = max(trace.shape[0] - 1, 1) * period_s
    return CoilElectrics(voltage, power, energy, power.max(axis=0), energy / duration)
