"""The vibroactuator's equations of motion (paper eqs. 1-9, closed as docs/model.md says).

State ``y`` [6]: lift z above the seat [m], its rate v [m/s], rotation theta [rad],
angular velocity w [rad/s], chamber pressure P_K [Pa], supply pressure at the
device's inlet P_1 [Pa]. The first five are the paper's; P_1 is the end of the
supply line, which the regulator feeds (an ideal supply pins it to the set-point).

The right-hand side :func:`rhs` is a pure compiled function of time, state, a
packed parameter vector (:func:`pack`, laid out by :data:`PARAMETER_LAYOUT`) and the regulator's
set-point table. Closure choices travel in the vector as integer codes, so one compiled function serves all.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from analysis.base.compiled import F1
from bench.device.fitpoly import N_COEF, monomials, nodes, poly
from bench.device.gas import LINEAR_DP, N_FLOW, critical_ratio, flow_coefficients, jet_thrust_fit, mass_flux_fit
from bench.device.jit import njit
from bench.device.params import CLOSURE_CHOICES, DRAG_UNIT, Device, OperatingPoint

GRAVITY = 9.81  # m/s^2
STATE_NAMES = ("lift", "velocity", "angle", "angular_velocity", "chamber_pressure", "supply_pressure")
STATE_UNITS = ("m", "m/s", "rad", "rad/s", "Pa", "Pa")
N_STATE = 6

@dataclass(frozen=True, kw_only=True)
class Slot:
    """One entry of the packed parameter vector's layout (:data:`PARAMETER_LAYOUT`).

    Parameters
    ----------
    name : str
        The module constant that holds its first index (``P_MASS``).
    offset : int
        Its first index in the vector [-].
    width : int
        How many entries it takes [-]: 1, or a block's length.
    unit : str
        The unit of its entries (UDUNITS spelling, "1" a pure number or an integer code; the
        drag's :data:`bench.device.params.DRAG_UNIT` follows its closure).
    description : str
        What it holds.
    constant : str or None
        The device constant (dotted, as :data:`bench.device.units.CONSTANT_UNITS` names it) that
        :func:`pack` copies into it unchanged whenever its mechanism is on; None for anything else.
    """

    name: str
    offset: int
    width: int
    unit: str
    description: str
    constant: str | None = None


_SLOTS: list[Slot] = []


def _slot(name: str, unit: str, description: str, *, width: int = 1, constant: str | None = None) -> int:
    """Append a slot to the layout and return its first index: the layout is the order of these calls."""
    offset = _SLOTS[-1].offset + _SLOTS[-1].width if _SLOTS else 0
    _SLOTS.append(Slot(name=name, offset=offset, width=width, unit=unit, description=description, constant=constant))
    return offset


# The packed parameter vector, one line per slot, in the order of the vector: the spec from which
# every index, the blocks' offsets and N_PARAM follow (PARAMETER_LAYOUT keeps it). Each name is a
# module-level int, which numba reads as a compile-time constant; a test checks that the name
# bound is the name the slot states. A new mechanism is a line at the end (the compiled
# extension modules and any vector kept from an older run read the earlier indices).
# Layout: the model's parameters (SI), then constants derived from them (so the right-hand side
# divides and takes roots less), then the gas's flow block (bench.device.gas.flow_coefficients,
# offsets F_*), then the port fraction's polynomial (port_coefficients), then the mechanisms.
P_MASS = _slot("P_MASS", "kg", "moving mass M", constant="mass")
P_INERTIA = _slot("P_INERTIA", "kg m2", "moment of inertia I = M r_gyr^2")
P_SPRING = _slot("P_SPRING", "N/m", "spring rate C", constant="coefficients.spring_rate")
P_TIGHT = _slot("P_TIGHT", "m", "spring tightening H_z (operating point)")
P_DAMP = _slot("P_DAMP", "kg/s", "viscous damping: K, or the residual damping beside the squeeze film")
P_KC = _slot("P_KC", "N/m", "seat contact stiffness k_c", constant="coefficients.contact_stiffness")
P_CC = _slot("P_CC", "kg/s", "seat contact damping for the restitution e of a free impact")
P_AREA = _slot("P_AREA", "m2", "pressure area A_p")
P_V0 = _slot("P_V0", "m3", "chamber volume with the lid seated V_0")
P_RT = _slot("P_RT", "J/kg", "R T")
P_BETA = _slot("P_BETA", "1", "heat capacity ratio beta", constant="gas.heat_capacity_ratio")
P_PATM = _slot("P_PATM", "Pa", "atmospheric pressure Patm", constant="gas.atmospheric_pressure")
P_POLY = _slot("P_POLY", "1", "polytropic index n of the chamber", constant="gas.polytropic_index")
P_A1 = _slot("P_A1", "m2", "supply channel's effective area mu1 pi r_1^2")
P_GAP_K = _slot("P_GAP_K", "m", "curtain's effective circumference mu2 2 pi r_g (times the film height: its area)")
P_SKIRT_A = _slot("P_SKIRT_A", "m2", "skirt annulus's effective area (curtain_series)")
P_LEAK = _slot("P_LEAK", "m", "seated film h_0", constant="geometry.leak_height")
P_GAP_LAW = _slot("P_GAP_LAW", "1", "gap_flow closure's code (GAP_*)")
P_LITERAL_A = _slot("P_LITERAL_A", "m2", "eq. 8's printed gap area mu2 pi r_k^2 (literal)")
P_HOLE_A = _slot("P_HOLE_A", "m2", "holes' effective area mu3 N_h pi r_h^2")
P_HOLE_R = _slot("P_HOLE_R", "m", "hole radius r_h", constant="geometry.hole_radius")
P_HOLE_COVER = _slot("P_HOLE_COVER", "m", "ports' lower edge above the seat line", constant="geometry.hole_cover")
P_GATING = _slot("P_GATING", "1", "hole_gating closure's code (GATE_*)")
P_HOLE_LAW = _slot("P_HOLE_LAW", "1", "hole_flow closure's code (HOLE_*)")
P_TORQUE_ARM = _slot("P_TORQUE_ARM", "m", "jets' lever arm times sin(gamma)")
P_DRAG = _slot("P_DRAG", DRAG_UNIT, "rotational drag b", constant="coefficients.drag")
P_DRAG_LAW = _slot("P_DRAG_LAW", "1", "drag closure's code (DRAG_*)")
P_LINE_G = _slot("P_LINE_G", "kg/(s Pa)", "regulator's output conductance (0: ideal supply)")
P_LINE_V = _slot("P_LINE_V", "m3", "supply line's volume")
P_TAB_DT = _slot("P_TAB_DT", "s", "set-point table's spacing")
P_RC = _slot("P_RC", "1", "critical pressure ratio r_c")
P_DAMP_LAW = _slot("P_DAMP_LAW", "1", "damping closure's code (DAMP_*)")
P_SQUEEZE = _slot("P_SQUEEZE", "kg m3/s", "squeeze-film damping times h^3")
P_INV_MASS = _slot("P_INV_MASS", "1/kg", "1 / M")
P_INV_INERTIA = _slot("P_INV_INERTIA", "1/(kg m2)", "1 / I")
P_PRELOAD = _slot("P_PRELOAD", "N", "M g + C H_z")
P_SRT = _slot("P_SRT", "m/s", "sqrt(R T)")
P_INV_SRT = _slot("P_INV_SRT", "s/m", "1 / sqrt(R T)")
P_POLY_RT = _slot("P_POLY_RT", "J/kg", "n R T")
P_POLY_AREA = _slot("P_POLY_AREA", "m2", "n A_p")
P_LINE_RT_V = _slot("P_LINE_RT_V", "J/(kg m3)", "R T / V_line")
P_PAPER_K = _slot("P_PAPER_K", "s/m", "eq. 9's printed flux factor / sqrt(R T)")
P_INV_HOLE_D = _slot("P_INV_HOLE_D", "1/m", "1 / (2 r_h)")
P_TAB_RATE = _slot("P_TAB_RATE", "1/s", "set-point table's samples per second")
P_FLOW = _slot("P_FLOW", "1", "gas flow block: bench.device.gas.flow_coefficients, offsets F_*", width=N_FLOW)
P_PORT = _slot("P_PORT", "1", "port fraction's polynomial: port_coefficients", width=N_COEF)
# The mechanisms of docs/model.md, Mechanisms: a flag (1 if any is on, so the paper profile's
# arithmetic is untouched), then each mechanism's constants (0 where it is off).
P_MECH = _slot("P_MECH", "1", "1 if any mechanism is on, else 0")
P_SPRING_CONTACT = _slot("P_SPRING_CONTACT", "m", "coil-contact compression s_b", constant="coefficients.spring_contact")
P_SPRING_PROG = _slot("P_SPRING_PROG", "N/m2", "progressive spring's C / (2 s_p)")
P_GUIDE_MU = _slot("P_GUIDE_MU", "1", "guide friction per newton of spring force", constant="coefficients.guide_friction")
P_LAND_A = _slot("P_LAND_A", "m2", "land relief: the land's area")
P_LAND_H = _slot("P_LAND_H", "m", "land relief height h_r", constant="geometry.land_relief_height")
P_FILM_FLOOR = _slot("P_FILM_FLOOR", "m", "closing seat film's floor h_min", constant="geometry.film_floor")
P_TAB_FIRST = _slot("P_TAB_FIRST", "1", "set-point table's first entry's index, a float holding an integer: 0 for a "
                    "table from t = 0; a running stand keeps only a window of its table (bench.stand.running)")
P_BEARING = _slot("P_BEARING", "N m", "rotation's Coulomb friction torque T_c (docs/model.md §5)",
                  constant="coefficients.bearing_torque")
P_FRICTION_V = _slot("P_FRICTION_V", "m/s", "guide friction's regularisation velocity (numerical, docs/model.md §13)",
                     constant="coefficients.friction_velocity")
P_SEAL_T = _slot("P_SEAL_T", "m", "seal band: the land's taper (0: off)", constant="geometry.seal_taper")
P_SEAL_A = _slot("P_SEAL_A", "m2", "seal band: the land's area")
P_SEAL_R = _slot("P_SEAL_R", "m", "seal band: the land's outer radius R_1")
P_SEAL_W = _slot("P_SEAL_W", "m", "seal band: the land's width R_1 - r_k")
#: The packed vector's layout in order, every slot with its offset, width, unit and description.
PARAMETER_LAYOUT: tuple[Slot, ...] = tuple(_SLOTS)
#: The packed vector's length.
N_PARAM = PARAMETER_LAYOUT[-1].offset + PARAMETER_LAYOUT[-1].width
#: The default velocity below which the guide's Coulomb friction is regularised (v / sqrt(v^2 + v_s^2))
#: [m/s]: ``coefficients.friction_velocity``'s default.
FRICTION_VELOCITY = 1.0e-3
#: Angular velocity below which the rotation's Coulomb torque is regularised (w / sqrt(w^2 + w_s^2))
#: [rad/s]: a numerical constant, far below any spin the tachometer reads (docs/model.md §5 shows the
#: settled spin converged in it).
SPIN_FRICTION_VELOCITY = 1.0e-3

GAP_CURTAIN, GAP_SERIES, GAP_LITERAL = 0, 1, 2
GATE_PORT, GATE_RAMP, GATE_ALWAYS = 0, 1, 2
HOLE_ORIFICE, HOLE_PAPER = 0, 1
DRAG_QUADRATIC, DRAG_LINEAR = 0, 1
DAMP_CONSTANT, DAMP_SQUEEZE = 0, 1


def _code(name: str, value: str) -> int:
    return CLOSURE_CHOICES[name].index(value)


@dataclass(frozen=True, kw_only=True)
class SupplyLine:
    """The regulator's output conductance and the line volume to the device.

    Parameters
    ----------
    conductance : float
        Regulator flow per pressure deficit [kg/(s Pa)]; its droop
        at flow W is W / conductance. 0 means an ideal supply (no droop, no line).
    volume : float
        Hose and inlet volume between regulator and throttle [m^3].
    """

    conductance: float = 0.0
    volume: float = 5.0e-5

    def __post_init__(self) -> None:
        if not (self.conductance >= 0 and math.isfinite(self.conductance)):
            raise ValueError(f"{self.conductance=} must be >= 0 [kg/(s Pa)]")
        if not (self.volume > 0 and math.isfinite(self.volume)):
            raise ValueError(f"{self.volume=} must be > 0 [m^3]")


def pack(device: Device, op: OperatingPoint, line: SupplyLine = SupplyLine(), table_dt: float = 1e-3) -> np.ndarray:
    """Flatten device, operating point and supply line into the vector :func:`rhs` reads.

    Parameters
    ----------
    device : Device
        The device's constants (SI).
    op : OperatingPoint
        Supply set point, tightening and hole angle (SI).
    line : SupplyLine
        The regulator's output conductance and the line's volume; the default is an ideal supply.
    table_dt : float
        Spacing of the set-point table handed to :func:`rhs` [s].
    """
    g, c, gas, cl = device.geometry, device.coefficients, device.gas, device.closures
    # NaN until written: a slot the layout declares and this function forgets reaches the
    # right-hand side as NaN, not as a plausible 0 (a test packs every profile and checks)
    p = np.full(N_PARAM, np.nan)
    p[P_MASS] = device.mass
    p[P_INERTIA] = device.inertia
    p[P_SPRING] = c.spring_rate
    p[P_TIGHT] = op.tightening
    p[P_DAMP] = c.residual_damping if cl.damping == "squeeze" else c.damping
    p[P_KC] = c.contact_stiffness
    # Kelvin-Voigt seat whose damping ratio gives restitution e for a free impact.
    ln_e = math.log(c.restitution)
    zeta = -ln_e / math.sqrt(math.pi**2 + ln_e**2)
    p[P_CC] = 2.0 * zeta * math.sqrt(c.contact_stiffness * device.mass)
    p[P_AREA] = device.pressure_area
    p[P_V0] = device.dead_volume
    p[P_RT] = gas.gas_constant * gas.temperature
    p[P_BETA] = gas.heat_capacity_ratio
    p[P_PATM] = gas.atmospheric_pressure
    p[P_POLY] = gas.polytropic_index
    p[P_A1] = c.mu_supply * math.pi * g.supply_radius**2
    p[P_GAP_K] = c.mu_gap * 2.0 * math.pi * g.seat_radius
    p[P_SKIRT_A] = c.mu_skirt * 2.0 * math.pi * g.body_radius * g.skirt_clearance
    p[P_LEAK] = g.leak_height
    p[P_GAP_LAW] = _code("gap_flow", cl.gap_flow)
    p[P_LITERAL_A] = c.mu_gap * math.pi * g.chamber_radius**2
    p[P_HOLE_A] = c.mu_holes * g.hole_count * math.pi * g.hole_radius**2
    p[P_HOLE_R] = g.hole_radius
    p[P_HOLE_COVER] = g.hole_cover
    p[P_GATING] = _code("hole_gating", cl.hole_gating)
    p[P_HOLE_LAW] = _code("hole_flow", cl.hole_flow)
    p[P_TORQUE_ARM] = g.moment_arm * math.sin(op.hole_angle)
    p[P_DRAG] = c.drag
    p[P_DRAG_LAW] = _code("drag", cl.drag)
    p[P_LINE_G] = line.conductance
    p[P_LINE_V] = line.volume
    p[P_TAB_DT] = table_dt
    p[P_RC] = critical_ratio(gas.heat_capacity_ratio)
    p[P_DAMP_LAW] = _code("damping", cl.damping)
    p[P_SQUEEZE] = device.squeeze_coefficient
    b = gas.heat_capacity_ratio
    p[P_INV_MASS] = 1.0 / device.mass
    p[P_INV_INERTIA] = 1.0 / device.inertia
    p[P_PRELOAD] = device.mass * GRAVITY + c.spring_rate * op.tightening
    p[P_SRT] = math.sqrt(p[P_RT])
    p[P_INV_SRT] = 1.0 / p[P_SRT]
    p[P_POLY_RT] = gas.polytropic_index * p[P_RT]
    p[P_POLY_AREA] = gas.polytropic_index * p[P_AREA]
    p[P_LINE_RT_V] = p[P_RT] / line.volume
    p[P_PAPER_K] = b * math.sqrt((2.0 / (b + 1.0)) ** (1.0 / (b - 1.0))) / p[P_SRT]
    p[P_INV_HOLE_D] = 0.5 / g.hole_radius
    p[P_TAB_RATE] = 1.0 / table_dt
    p[P_FLOW:P_FLOW + N_FLOW] = flow_coefficients(b)
    p[P_PORT:P_PORT + N_COEF] = port_coefficients()
    # a mechanism that is off leaves its slots 0, which its branch of the right-hand side tests
    p[P_SPRING_CONTACT:P_SPRING_PROG + 1] = 0.0
    if c.spring_progression > 0.0:
        p[P_SPRING_CONTACT] = c.spring_contact
        p[P_SPRING_PROG] = c.spring_rate / (2.0 * c.spring_progression)
    p[P_GUIDE_MU] = c.guide_friction
    p[P_LAND_A:P_LAND_H + 1] = 0.0
    if g.land_relief_height > 0.0:
        p[P_LAND_A] = device.land_area
        p[P_LAND_H] = g.land_relief_height
    p[P_FILM_FLOOR] = g.film_floor
    p[P_TAB_FIRST] = 0.0
    p[P_BEARING] = c.bearing_torque
    p[P_FRICTION_V] = c.friction_velocity
    p[P_SEAL_T:P_SEAL_W + 1] = 0.0
    if g.seal_taper > 0.0:
        p[P_SEAL_T] = g.seal_taper
        p[P_SEAL_A] = device.land_area
        p[P_SEAL_R] = g.lid_chamber_radius
        p[P_SEAL_W] = g.lid_chamber_radius - g.chamber_radius
    p[P_MECH] = 1.0 if (p[P_SPRING_PROG] > 0.0 or p[P_GUIDE_MU] > 0.0 or p[P_LAND_A] > 0.0
                        or p[P_SEAL_T] > 0.0) else 0.0
    return p


def initial_state(device: Device, supply_pressure: float) -> np.ndarray:
    """Lid seated and still, chamber at Patm, the line charged to ``supply_pressure`` [Pa].

    This is the instant the valve to the device opens: nothing moves yet.
    """
    y = np.zeros(N_STATE)
    y[4] = device.gas.atmospheric_pressure
    y[5] = supply_pressure
    return y


@njit(inline=True)
def table_value(table: np.ndarray, rate: float, t: float, first: float = 0.0) -> float:
    """Linear interpolation in a table sampled at ``rate`` [1/s] from t = 0, held at its ends.

    ``table[0]`` is the entry of index ``first`` (a window of a longer table): the index and the
    fraction are those of the whole table, so a window gives the whole table's numbers.
    """
    x = t * rate
    if x <= 0.0:
        return table[0]
    i = int(x)
    f = x - i
    i -= int(first)
    if i >= table.shape[0] - 1:
        return table[table.shape[0] - 1]
    return table[i] * (1.0 - f) + table[i + 1] * f


@njit
def port_fraction(opening: float, radius: float) -> float:
    """Uncovered fraction of a round port of given radius whose edge has moved by ``opening`` [m]."""
    if opening <= 0.0:
        return 0.0
    if opening >= 2.0 * radius:
        return 1.0
    d = radius - opening
    seg = radius * radius * math.acos(d / radius) - d * math.sqrt(2.0 * radius * opening - opening * opening)
    return seg / (math.pi * radius * radius)


def _port_fraction_exact(s: np.ndarray) -> np.ndarray:
    """:func:`port_fraction` at s = opening / diameter in [0, 1], in extended precision.

    With x = 4 asin(sqrt(s)) (twice the segment's angle) the fraction is (x - sin x) / (2 pi);
    a series takes x - sin x for small x, where the difference cancels.
    """
    x = 4 * np.arcsin(np.sqrt(np.asarray(s, dtype=np.longdouble)))
    series = np.zeros_like(x)
    term = x**3 / 6
    for k in range(3, 27, 2):
        series += term
        term = -term * x * x / ((k + 1) * (k + 2))
    return np.where(x < 0.5, series, x - np.sin(x)) / (2 * np.pi)


@functools.lru_cache(maxsize=1)
def port_coefficients() -> np.ndarray:
    """Polynomial F with :func:`port_fraction` = s^(3/2) F(4 s - 1) for s = opening / diameter <= 1/2.

    The fraction grows as s^(3/2) from the port's edge; F is smooth on [0, 1/2] and the
    polynomial (degree 16, :mod:`bench.device.fitpoly`) is within 1e-15 of it. The upper half
    follows from the symmetry f(s) = 1 - f(1 - s). Read-only, (N_COEF,).
    """
    s = (nodes() + 1.0) / 4.0
    c = monomials(_port_fraction_exact(s) / np.asarray(s, dtype=np.longdouble) ** 1.5)
    c.setflags(write=False)
    return c


@njit(inline=True)
def port_fraction_fit(opening: float, inv_diameter: float, c: np.ndarray, o: int) -> float:
    """:func:`port_fraction` through the fit ``c[o:o + N_COEF]`` (:func:`port_coefficients`).

    Parameters
    ----------
    opening : float
        Travel of the port's edge [m].
    inv_diameter : float
        1 / (2 radius) [1/m].
    c : ndarray
        The packed parameter vector holding the fit.
    o : int
        The fit's first index in ``c``.
    """
    s = opening * inv_diameter
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    q = min(s, 1.0 - s)
    f = q * math.sqrt(q) * poly(4.0 * q - 1.0, c, o)
    return f if s <= 0.5 else 1.0 - f


@njit(inline=True)
def film_height(z: float, p: np.ndarray) -> float:
    """Height of the film between lid and seat [m]: the lift plus the seated film h_0.

    With a film floor h_min > 0 (a compliant seat, docs/model.md "Mechanisms") the film closes as
    the lid presses into the seat, h = max(h_0 + z, h_min) for z < 0: the seat seals under load
    and the squeeze film holds the lid as it leaves. Without it the film stays h_0 below the seat.
    """
    if z < 0.0 and p[P_FILM_FLOOR] > 0.0:
        return max(z + p[P_LEAK], p[P_FILM_FLOOR])
    return max(z, 0.0) + p[P_LEAK]


@njit(inline=True)
def flows(y: np.ndarray, p: np.ndarray, p1: float):
    """Mass flows [kg/s]: supply W1, gap W2, holes W3; and the jets' torque [N m]."""
    z = y[0]
    pk = y[4]
    patm = p[P_PATM]
    w1 = p[P_A1] * mass_flux_fit(p1, pk, p, P_FLOW, p[P_INV_SRT])
    # gap and holes both discharge from the chamber to Patm: one flux serves both
    phi_out = mass_flux_fit(pk, patm, p, P_FLOW, p[P_INV_SRT])
    h = film_height(z, p)
    law = int(p[P_GAP_LAW])
    if law == GAP_LITERAL:
        a2 = p[P_LITERAL_A]
    else:
        a2 = p[P_GAP_K] * h
        if law == GAP_SERIES:
            a_s = p[P_SKIRT_A]
            a2 = a2 * a_s / math.sqrt(a2 * a2 + a_s * a_s)
    w2 = a2 * phi_out
    gating = int(p[P_GATING])
    opening = h - p[P_HOLE_COVER]
    if gating == GATE_PORT:
        gate = port_fraction_fit(opening, p[P_INV_HOLE_D], p, P_PORT)
    elif gating == GATE_RAMP:
        gate = min(1.0, max(opening, 0.0) * p[P_INV_HOLE_D])
    else:
        gate = 1.0
    a3 = p[P_HOLE_A] * gate
    if int(p[P_HOLE_LAW]) == HOLE_PAPER:
        # eq. 9 as printed: always choked, with the printed (too large) flux factor.
        # the printed law jumps from 0 to its full value at P_K = Patm; a ramp over
        # the orifice law's linear band keeps it continuous (the solver stalls otherwise)
        w3 = a3 * pk * p[P_PAPER_K] * min(1.0, (pk - patm) * (1.0 / LINEAR_DP)) if pk > patm else 0.0
    else:
        w3 = a3 * phi_out
    return w1, w2, w3, jet_thrust_fit(pk, patm, p, P_FLOW, p[P_SRT], w3, a3) * p[P_TORQUE_ARM]


@njit(inline=True)
def mechanism_force(z: float, v: float, pk: float, p: np.ndarray) -> float:
    """Force on the lid [N, up] of the mechanisms that are off in the paper profile (docs/model.md, Mechanisms).

    - coil contact: beyond the compression s_b the rate rises as C (1 + (s - s_b) / s_p), i.e. an
      extra force C (s - s_b)^2 / (2 s_p) downwards;
    - guide friction: Coulomb friction mu_g times the spring force (the side load of a compressed
      coil spring grows with its force), against the motion, regularised below the friction velocity;
    - land relief: the land r_k..R_1 carries chamber pressure while seated and loses it as the
      curtain opens, (P_K - Patm) A_land h / (h + h_r) less lift at lift h;
    - seal band: pressed in by z < 0, the tapered land touches from R_1 inwards over
      w = W min(1, -z / t) and seals there; the band's share of the land loses the chamber
      pressure, (P_K - Patm) A_land (1 - phi) less lift with phi = ((R_1 - w)^2 - r_k^2) / (R_1^2 - r_k^2).
    """
    s = z + p[P_TIGHT]
    spring = p[P_PRELOAD] - p[P_MASS] * GRAVITY + p[P_SPRING] * z
    f = 0.0
    e = s - p[P_SPRING_CONTACT]
    if p[P_SPRING_PROG] > 0.0 and e > 0.0:
        extra = p[P_SPRING_PROG] * e * e
        spring += extra
        f -= extra
    if p[P_GUIDE_MU] > 0.0:
        f -= p[P_GUIDE_MU] * abs(spring) * v / math.sqrt(v * v + p[P_FRICTION_V] * p[P_FRICTION_V])
    if p[P_LAND_A] > 0.0 and z > 0.0:
        f -= (pk - p[P_PATM]) * p[P_LAND_A] * z / (z + p[P_LAND_H])
    if p[P_SEAL_T] > 0.0 and z < 0.0:
        w = p[P_SEAL_W] * min(1.0, -z / p[P_SEAL_T])
        r_in = p[P_SEAL_R] - p[P_SEAL_W]
        r_s = p[P_SEAL_R] - w
        outer = p[P_SEAL_R] * p[P_SEAL_R] - r_in * r_in
        f -= (pk - p[P_PATM]) * p[P_SEAL_A] * (1.0 - (r_s * r_s - r_in * r_in) / outer)
    return f


@njit(nrt=False)
def rhs(t: float, y: np.ndarray, p: np.ndarray, table: np.ndarray, dy: np.ndarray) -> None:
    """Time derivative of the state, written into ``dy`` (no allocation on the hot path).

    Parameters
    ----------
    t : float
        Time [s].
    y : ndarray (6,)
        State (see module docstring), SI.
    p : ndarray
        Packed parameters from :func:`pack`.
    table : ndarray
        Regulator set-point [Pa] sampled every ``p[P_TAB_DT]`` s from t = 0.
    dy : ndarray (6,)
        Output.
    """
    z = y[0]
    v = y[1]
    w = y[3]
    pk = y[4]
    p_set = table_value(table, p[P_TAB_RATE], t, p[P_TAB_FIRST])
    g_line = p[P_LINE_G]
    p1 = y[5] if g_line > 0.0 else p_set
    w1, w2, w3, torque = flows(y, p, p1)

    # Seat: one-sided Kelvin-Voigt contact that never pulls the lid down onto it.
    fc = 0.0
    if z < 0.0:
        fc = max(0.0, -p[P_KC] * z - p[P_CC] * v)
    if int(p[P_DAMP_LAW]) == DAMP_SQUEEZE:
        # the air film on the land damps as 1/h^3: strong near the seat, nil in flight
        h = film_height(z, p)
        damp = p[P_DAMP] + p[P_SQUEEZE] / (h * h * h)
    else:
        damp = p[P_DAMP]
    force = p[P_AREA] * (pk - p[P_PATM]) - p[P_PRELOAD] - p[P_SPRING] * z - damp * v + fc
    if p[P_MECH] != 0.0:
        force += mechanism_force(z, v, pk, p)

    if int(p[P_DRAG_LAW]) == DRAG_QUADRATIC:
        drag = p[P_DRAG] * w * abs(w)
    else:
        drag = p[P_DRAG] * w
    if p[P_BEARING] > 0.0:
        drag += p[P_BEARING] * w / math.sqrt(w * w + SPIN_FRICTION_VELOCITY * SPIN_FRICTION_VELOCITY)

    inv_vol = 1.0 / (p[P_V0] + p[P_AREA] * z)
    dy[0] = v
    dy[1] = force * p[P_INV_MASS]
    dy[2] = w
    dy[3] = (torque - drag) * p[P_INV_INERTIA]
    dy[4] = (p[P_POLY_RT] * (w1 - w2 - w3) - p[P_POLY_AREA] * pk * v) * inv_vol
    if g_line > 0.0:
        dy[5] = p[P_LINE_RT_V] * (g_line * (p_set - y[5]) - w1)
    else:
        # ideal supply: P_1 is the set-point itself (filled in by ideal_supply_column);
        # integrating the table's kinks would only cost steps
        dy[5] = 0.0


def ideal_supply_column(first: int, n: int, fs: float, p: np.ndarray, table: np.ndarray) -> np.ndarray | None:
    """P_1 [Pa] at ``n`` grid instants when the supply is ideal (the set-point), else None.

    The instants are k / fs from k = ``first``.
    """
    if p[P_LINE_G] > 0.0:
        return None
    out = np.empty(n)
    _fill_table(out, first, 1.0 / fs, table, p[P_TAB_RATE], int(p[P_TAB_FIRST]))
    return out


@njit(export=f"void({F1}, int64, float64, {F1}, float64, int64)")
def _fill_table(out: np.ndarray, first: int, dt_out: float, table: np.ndarray, rate: float, entry0: int) -> None:
    """:func:`table_value` at t = (first + k) dt_out for every k, bit for bit, one table interval at a time.

    Within an interval the samples need no branch and no indexed load, so the loop
    vectorises (with the rate instead of a division per sample; docs/model.md §9 has the
    figures); the interval's ends are found with the very expression table_value evaluates.
    ``table[0]`` is the whole table's entry ``entry0`` (a window, as in :func:`table_value`).
    """
    n = out.shape[0]
    last = table.shape[0] - 1 + entry0
    k = 0
    while k < n and (first + k) * dt_out * rate <= 0.0:  # t = 0 reads the first entry
        out[k] = table[0]
        k += 1
    if k >= n:
        return
    i = int((first + k) * dt_out * rate)
    samples_per_interval = 1.0 / (dt_out * rate)
    while i < last and k < n:
        # k_end: the first sample with x = (first + k) dt_out rate >= i + 1 (a guess, then exact)
        guess = (i + 1) * samples_per_interval - first
        k_end = n if guess >= n else max(k, int(guess))
        while k_end > k and (first + k_end - 1) * dt_out * rate >= i + 1:
            k_end -= 1
        while k_end < n and (first + k_end) * dt_out * rate < i + 1:
            k_end += 1
        a = table[i - entry0]
        b = table[i + 1 - entry0]
        for kk in range(k, k_end):
            f = (first + kk) * dt_out * rate - i
            out[kk] = a * (1.0 - f) + b * f
        k = k_end
        i += 1
    for kk in range(k, n):
        out[kk] = table[last - entry0]


def rhs_py(device: Device, op: OperatingPoint, table: np.ndarray, line: SupplyLine = SupplyLine(),
           table_dt: float = 1e-3):
    """The same right-hand side as a ``f(t, y) -> dy`` callable, for scipy's solvers."""
    p = pack(device, op, line, table_dt)

    def f(t, y):
        dy = np.empty(N_STATE)
        rhs(float(t), np.ascontiguousarray(y, dtype=np.float64), p, table, dy)
        return dy

    f.params, f.table = p, table  # type: ignore[attr-defined]  # the packed inputs travel with the function
    return f
