"""The supply hose as a distributed acoustic line (docs/model.md §12, "The supply hose").

The stand's model lumps the regulator's hose into one volume (:class:`bench.device.model.SupplyLine`):
the line's pressure is one state. A hose of length L is a wave line: open at the regulator (its
output conductance G is about 12 times the hose's characteristic admittance), nearly closed at the
device (the throttle's admittance is small), so its first resonance is near the quarter wave
c / 4L, 43 Hz for a 2 m hose, in the device's band. This module gives the line's small-signal
behaviour about a steady flow, in the frequency domain, per unit length (mass flow q [kg/s],
pressure p [Pa]):

    -dp/dx = Z(s) q,    -dq/dx = Y(s) p,    Gamma = sqrt(Z Y),   Z_c = sqrt(Z / Y)

and the two-port [p_0, q_0] = [[cosh GL, Z_c sinh GL], [sinh GL / Z_c, cosh GL]] [p_L, q_L]
from the regulator's end (x = 0) to the device's (x = L).

Two friction models (``Hose.friction``):

- ``"dissipative"`` (default): the low-reduced-frequency model of Zwikker and Kosten (1949;
  Tijdeman, J. Sound Vib. 39, 1975; Stinson, JASA 89, 1991), exact for a laminar oscillating flow
  in a rigid round tube: Z = (s / A) I_0(y) / I_2(y) with y = r sqrt(s / nu) (Poiseuille's
  resistance at low frequency, the inertance 1/A with its boundary layer's loss at high), and
  Y = (s A / (beta R T)) (beta - (beta - 1) I_2(y_t) / I_0(y_t)), y_t = r sqrt(s Pr / nu)
  (isothermal compliance at low frequency, adiabatic at high). The mean flow through the hose is
  turbulent at the device's flows (Re ~ 1e4), and its quasi-steady friction is larger: the excess of
  the turbulent incremental resistance over the laminar one (Churchill's friction factor) is
  added to Z as a frequency-independent resistance (the quasi-steady-turbulent-plus-laminar-
  unsteady split of water-hammer practice, e.g. Vardy and Brown, J. Hydraul. Res. 33, 1995).
- ``"quasi-steady"``: Z = s / A + R' (R' the incremental resistance of the steady flow at this
  mean flow, Churchill's factor) and Y = s A / (beta R T) (adiabatic): the model a lumped ladder
  of segments reproduces exactly as its segments shrink (:mod:`bench.studies.hose` tests it).

Left out, with their size: the mean flow's convection (Mach 0.07 at 1 g/s in 6 mm), the wall's
compliance (a polyurethane tube of 4 mm bore and 1 mm wall, E ~ 30 MPa, lowers c by ~1 %), the
linearisation about the mean pressure where the steady fall along the hose is a large share of it
(at test 7's 3.6 g/s a 4 mm hose loses 0.9 bar a metre: such a hose cannot feed the device, and the
study reports the fall beside every figure).

The linear stability study's line. A run on a hose (``bench run --hose-length --hose-bore``) takes the
:class:`Hose`'s constants and integrates it as a ladder (:mod:`bench.device.ladder`), not with these
frequency-domain functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bench.device.jit import njit
from bench.device.params import Gas

#: Prandtl number of air at 20 °C [-] (VDI Heat Atlas, 2nd ed., 2010, D2.2: 0.71).
PRANDTL = 0.71
#: Friction models of the hose (module docstring).
FRICTION_MODELS = ("dissipative", "quasi-steady")
#: Plausible bores of the stand's hose [m]: pneumatic tubing of 6 to 10 mm outer diameter has 4 to 8 mm bore
#: (SMC TU polyurethane series: 6/4, 8/5, 10/6.5 mm; Festo PUN: 6/4, 8/5.7 mm; a 1/4" rubber air hose 6.35 mm).
BORE_RANGE = (4.0e-3, 8.0e-3)
#: Plausible lengths from regulator to device [m]: a bench's hose, 1 to 5 m.
LENGTH_RANGE = (1.0, 5.0)
#: The volume at the device's end between the hose and the throttle [m^3] and its range: a push-in
#: fitting, a ball valve and the device's inlet bore (r_1 1.5 mm, l_1 11 mm: 0.08 cm^3), 1-5 cm^3.
#: Not measured on the stand.
END_VOLUME = 2.0e-6
END_VOLUME_RANGE = (0.0, 2.0e-5)
#: Reynolds number below which Churchill's correlation is taken laminar exactly (64 / Re) [-].
LAMINAR_RE = 1.0e3


@dataclass(frozen=True, kw_only=True)
class Hose:
    """The hose from the regulator to the device's inlet, a distributed line.

    Parameters
    ----------
    length : float
        L [m], >= 0 (0: no hose, the end volume alone is the line). Typical 1-5 m (:data:`LENGTH_RANGE`).
    bore : float
        Inner diameter d [m], 1-25 mm. Typical 4-8 mm (:data:`BORE_RANGE`).
    end_volume : float
        Lumped volume at the device's end [m^3] (:data:`END_VOLUME`), isothermal like the model's line.
    friction : str
        ``"dissipative"`` or ``"quasi-steady"`` (:data:`FRICTION_MODELS`).
    roughness : float
        The bore's absolute roughness [m] for the steady friction; drawn polymer tubing is smooth
        (1.5 µm, the value tables give for drawn tubing).
    """

    length: float
    bore: float
    end_volume: float = END_VOLUME
    friction: str = "dissipative"
    roughness: float = 1.5e-6

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length) and 0.0 <= self.length <= 100.0):
            raise ValueError(f"hose length={self.length!r} must lie in [0, 100] m")
        if not (math.isfinite(self.bore) and 1.0e-3 <= self.bore <= 25.0e-3):
            raise ValueError(f"hose bore={self.bore!r} must lie in [1, 25] mm (given in m)")
        if not (math.isfinite(self.end_volume) and 0.0 <= self.end_volume <= 1.0e-3):
            raise ValueError(f"hose end_volume={self.end_volume!r} must lie in [0, 1e-3] m^3")
        if self.friction not in FRICTION_MODELS:
            raise ValueError(f"hose friction={self.friction!r} must be one of {', '.join(FRICTION_MODELS)}")
        if not (math.isfinite(self.roughness) and 0.0 <= self.roughness < 0.05 * self.bore):
            raise ValueError(f"hose roughness={self.roughness!r} must lie in [0, bore / 20) m")
        if self.length == 0.0 and self.end_volume == 0.0:
            raise ValueError("a hose of length 0 needs an end volume > 0 (the line must hold some air)")

    @property
    def area(self) -> float:
        """The bore's cross-section [m^2]."""
        return math.pi * self.bore * self.bore / 4.0

    @property
    def volume(self) -> float:
        """The hose's and the end volume's air [m^3]."""
        return self.area * self.length + self.end_volume


def wave_speed(gas: Gas) -> float:
    """The adiabatic speed of sound sqrt(beta R T) [m/s]: the hose's wave speed well above its viscous band."""
    return math.sqrt(gas.heat_capacity_ratio * gas.gas_constant * gas.temperature)


def quarter_wave_frequency(hose: Hose, gas: Gas) -> float:
    """The quarter wave c / 4L [Hz]: the first resonance of a hose open at one end and closed at the other (inf for L = 0)."""
    return wave_speed(gas) / (4.0 * hose.length) if hose.length > 0 else math.inf


def friction_factor(reynolds: float, relative_roughness: float) -> float:
    """Darcy friction factor f [-] of a round pipe, every regime (Churchill, Chem. Eng. 84(24), 1977).

    f = 8 ((8/Re)^12 + (A + B)^(-3/2))^(1/12), A = (2.457 ln(1 / ((7/Re)^0.9 + 0.27 eps/d)))^16,
    B = (37530 / Re)^16: 64/Re when laminar, Colebrook's when turbulent, a smooth blend between.
    Below Re 1000 it is 64/Re exactly (Churchill's differs by < 1e-9 there).
    """
    if reynolds <= 0.0:
        return math.inf
    if reynolds < LAMINAR_RE:
        return 64.0 / reynolds
    return float(churchill(reynolds, relative_roughness))


@njit(inline=True)
def churchill(reynolds: float, relative_roughness: float) -> float:
    """Churchill's f [-] at ``reynolds`` >= :data:`LAMINAR_RE` [-]: :func:`friction_factor`'s, and the run's ladder's."""
    a = (2.457 * math.log(1.0 / ((7.0 / reynolds) ** 0.9 + 0.27 * relative_roughness))) ** 16
    b = (37530.0 / reynolds) ** 16
    return 8.0 * ((8.0 / reynolds) ** 12 + (a + b) ** -1.5) ** (1.0 / 12.0)


def density(pressure: float, gas: Gas) -> float:
    """Air's density p / (R T) [kg/m^3] at ``pressure`` [Pa]."""
    return pressure / (gas.gas_constant * gas.temperature)


def reynolds_number(hose: Hose, flow: float, gas: Gas) -> float:
    """Re = 4 W / (pi d mu) [-] of a mass flow ``flow`` [kg/s] (independent of the pressure)."""
    return 4.0 * abs(flow) / (math.pi * hose.bore * gas.viscosity)


def pressure_gradient(hose: Hose, flow: float, pressure: float, gas: Gas) -> float:
    """Steady friction's pressure fall per length f rho u^2 / (2 d) [Pa/m] at mass flow ``flow`` [kg/s].

    ``pressure`` [Pa] sets the density; signed like the flow.
    """
    if flow == 0.0:
        return 0.0
    rho = density(pressure, gas)
    u = flow / (rho * hose.area)
    f = friction_factor(reynolds_number(hose, flow, gas), hose.roughness / hose.bore)
    return f * rho * u * abs(u) / (2.0 * hose.bore)


def steady_drop(hose: Hose, flow: float, inlet_pressure: float, gas: Gas) -> float:
    """The steady pressure fall along the hose [Pa] for mass flow ``flow`` [kg/s] from ``inlet_pressure`` [Pa].

    Isothermal compressible pipe flow with the kinetic energy's change left out (Mach < 0.3):
    p_0^2 - p_L^2 = f (L / d) (W / A)^2 R T, f Churchill's (:func:`friction_factor`; Re does not depend
    on the pressure). A flow the hose cannot carry (p_L^2 <= 0) returns the whole inlet pressure.
    """
    if flow == 0.0 or hose.length == 0.0:
        return 0.0
    f = friction_factor(reynolds_number(hose, flow, gas), hose.roughness / hose.bore)
    flux = flow / hose.area
    rhs = inlet_pressure * inlet_pressure - f * hose.length / hose.bore * flux * flux * gas.gas_constant * gas.temperature
    return inlet_pressure - math.sqrt(rhs) if rhs > 0.0 else inlet_pressure


def inlet_pressure_for(hose: Hose, flow: float, outlet_pressure: float, gas: Gas) -> float:
    """The pressure [Pa] the hose's regulator end needs to deliver ``flow`` [kg/s] at ``outlet_pressure`` [Pa].

    :func:`steady_drop`'s law solved the other way: p_0 = sqrt(p_L^2 + f (L / d) (W / A)^2 R T).
    """
    if flow == 0.0 or hose.length == 0.0:
        return outlet_pressure
    f = friction_factor(reynolds_number(hose, flow, gas), hose.roughness / hose.bore)
    flux = flow / hose.area
    return math.sqrt(outlet_pressure * outlet_pressure
                     + f * hose.length / hose.bore * flux * flux * gas.gas_constant * gas.temperature)


def laminar_resistance(hose: Hose, pressure: float, gas: Gas) -> float:
    """Poiseuille's resistance per length to a mass flow, 128 mu / (pi d^4 rho) [Pa s/(kg m)]."""
    return 128.0 * gas.viscosity / (math.pi * hose.bore**4 * density(pressure, gas))


def incremental_resistance(hose: Hose, flow: float, pressure: float, gas: Gas) -> float:
    """d(-dp/dx)/dW of the steady flow [Pa s/(kg m)]: the friction a small change of flow meets.

    Central difference of :func:`pressure_gradient` over 1e-4 of the flow; Poiseuille's at no flow.
    In the laminar regime it is Poiseuille's, in the turbulent one ~1.75 times the secant (Blasius).
    """
    if flow == 0.0:
        return laminar_resistance(hose, pressure, gas)
    h = 1.0e-4 * abs(flow)
    return (pressure_gradient(hose, flow + h, pressure, gas) - pressure_gradient(hose, flow - h, pressure, gas)) / (2 * h)


def _bessel_ratio(y: np.ndarray) -> np.ndarray:
    """I_2(y) / I_0(y) for complex y [-] (the share of the tube's section the wall's layer does not hold back)."""
    from scipy.special import ive

    return ive(2, y) / ive(0, y)


@dataclass(frozen=True, kw_only=True)
class LineConstants:
    """The hose's per-length impedance and admittance about one mean state.

    Build with :func:`line_constants`; call :meth:`series` and :meth:`shunt` at Laplace variables s [1/s].

    Attributes
    ----------
    hose : Hose
    pressure : float
        Mean pressure in the hose [Pa].
    flow : float
        Mean mass flow [kg/s].
    kinematic_viscosity : float
        nu = mu / rho at the mean pressure [m^2/s].
    extra_resistance : float
        Resistance per length added to the laminar model [Pa s/(kg m)]: ``dissipative``, the turbulent
        excess over Poiseuille's; ``quasi-steady``, the whole incremental resistance.
    beta, gas_rt : float
        Heat capacity ratio [-] and R T [J/kg].
    """

    hose: Hose
    pressure: float
    flow: float
    kinematic_viscosity: float
    extra_resistance: float
    beta: float
    gas_rt: float

    def series(self, s: np.ndarray) -> np.ndarray:
        """Z(s) [Pa s/(kg m)]: -dp/dx per mass flow."""
        s = np.asarray(s, dtype=complex)
        a = self.hose.area
        if self.hose.friction == "quasi-steady":
            return s / a + self.extra_resistance
        y = 0.5 * self.hose.bore * np.sqrt(s / self.kinematic_viscosity)
        return s / a / _bessel_ratio(y) + self.extra_resistance

    def shunt(self, s: np.ndarray) -> np.ndarray:
        """Y(s) [kg/(s Pa m)]: -dq/dx per pressure."""
        s = np.asarray(s, dtype=complex)
        a, b = self.hose.area, self.beta
        if self.hose.friction == "quasi-steady":
            return s * a / (b * self.gas_rt)
        y_t = 0.5 * self.hose.bore * np.sqrt(s * PRANDTL / self.kinematic_viscosity)
        return s * a / (b * self.gas_rt) * (b - (b - 1.0) * _bessel_ratio(y_t))

    def two_port(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(cosh GL, Z_c sinh GL, sinh GL / Z_c) at ``s``: the hose's transmission matrix's entries.

        Written as Z L shc(GL) and Y L shc(GL) with shc(x) = sinh(x) / x, which depend on
        Gamma^2 = Z Y only: the square root's branch does not matter, and L = 0 gives the identity.
        """
        z, yv = self.series(s), self.shunt(s)
        g_l = np.sqrt(z * yv) * self.hose.length
        small = np.abs(g_l) < 1e-4
        safe = np.where(small, 1.0, g_l)
        shc = np.where(small, 1.0 + g_l * g_l / 6.0, np.sinh(safe) / safe)
        return np.cosh(g_l), z * self.hose.length * shc, yv * self.hose.length * shc


def line_constants(hose: Hose, flow: float, pressure: float, gas: Gas) -> LineConstants:
    """The hose's :class:`LineConstants` at mean mass flow ``flow`` [kg/s] and mean pressure ``pressure`` [Pa]."""
    r_inc = incremental_resistance(hose, flow, pressure, gas)
    if hose.friction == "dissipative":
        extra = max(0.0, r_inc - laminar_resistance(hose, pressure, gas))
    else:
        extra = r_inc
    return LineConstants(hose=hose, pressure=pressure, flow=flow,
                         kinematic_viscosity=gas.viscosity / density(pressure, gas), extra_resistance=extra,
                         beta=gas.heat_capacity_ratio, gas_rt=gas.gas_constant * gas.temperature)


__all__ = [
    "BORE_RANGE",
    "END_VOLUME",
    "END_VOLUME_RANGE",
    "FRICTION_MODELS",
    "LAMINAR_RE",
    "LENGTH_RANGE",
    "PRANDTL",
    "Hose",
    "LineConstants",
    "churchill",
    "density",
    "friction_factor",
    "incremental_resistance",
    "inlet_pressure_for",
    "laminar_resistance",
    "line_constants",
    "pressure_gradient",
    "quarter_wave_frequency",
    "reynolds_number",
    "steady_drop",
    "wave_speed",
]
