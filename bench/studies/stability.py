"""The lid's linear stability: why the device oscillates, or does not.

:func:`analyse` finds a setting's steady states (:mod:`bench.studies.equilibria`), linearises each
(:mod:`bench.studies.linearisation`) and says what they predict for a start from rest, with the
term that decides it; :func:`boundaries` follows one parameter along a row to the lift-off and
Hopf points. :mod:`bench.studies.stability_report` writes an analysis as ``bench stability``'s JSON.

Rotation (theta, omega) does not feed back into lift or pressure: theta is cyclic (its eigenvalue
is 0) and omega has its own real eigenvalue -2 b |omega| / I, reported but not part of the verdict.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from analysis.base.units import PA_PER_BAR
from bench.studies.equilibria import Equilibria, Setting, equilibria
from bench.studies.linearisation import Linearisation, Mode, linearise


@dataclass(frozen=True, kw_only=True, eq=False)
class StabilityAnalysis:
    """Equilibria, their linearisations and what they predict for a start from rest.

    Attributes
    ----------
    setting : Setting
    equilibria : Equilibria
    seated : Linearisation
        At the seated balance (meaningful when it holds).
    floats : tuple of Linearisation
        One per floating equilibrium.
    """

    setting: Setting
    equilibria: Equilibria
    seated: Linearisation
    floats: tuple[Linearisation, ...]

    @property
    def prediction(self) -> str:
        """What the linear analysis predicts for a start from rest.

        ``"seated"`` (the seat holds: nothing lifts), ``"float"`` (a stable float exists: a start
        from rest may settle on it) or ``"oscillates"`` (no stable steady state).
        """
        if self.equilibria.seated_holds:
            return "seated"
        if any(lin.stable for lin in self.floats):
            return "float"
        return "oscillates"

    @property
    def float_mode(self) -> Mode | None:
        """The lowest float's mode (None without a float)."""
        return self.floats[0].mode if self.floats else None

    def verdict(self) -> str:
        """One sentence: what the linear analysis predicts and the term that decides it."""
        eq = self.equilibria
        if eq.seated_holds:
            return (f"seated: the chamber settles at {eq.seated.chamber_pressure / PA_PER_BAR:.4f} bar, "
                    f"{eq.seated.margin:.0f} Pa below the lift-off pressure "
                    f"{eq.seated.lift_pressure / PA_PER_BAR:.4f} bar; nothing lifts")
        if not self.floats:
            return "no steady state: the lid cannot float and the seat does not hold"
        lin = self.floats[0]
        r = lin.reduced
        state = "stable" if lin.stable else "unstable"
        why = (f"k_a/K_g = {r.drive_ratio:.3g} (stable without damping below 1), damping {r.damping:.3g} kg/s "
               f"against the critical {r.critical_damping:.3g} kg/s")
        tail = "a start from rest may settle on it" if lin.stable else "the lid self-oscillates"
        return (f"floating at {lin.equilibrium.lift * 1e3:.4f} mm is {state}: growth rate "
                f"{lin.mode.growth_rate:+.3g} 1/s at {lin.mode.frequency_hz:.3g} Hz; {why}; {tail}")


def analyse(setting_: Setting) -> StabilityAnalysis:
    """Equilibria and linear stability of one setting."""
    eq = equilibria(setting_)
    return StabilityAnalysis(setting=setting_, equilibria=eq, seated=linearise(setting_, eq.seated),
                             floats=tuple(linearise(setting_, f) for f in eq.floats))


def lowest_float_growth(s: Setting) -> float:
    """Growth rate of the lowest float's mode [1/s]; NaN where the seat holds or nothing floats."""
    a = analyse(s)
    if a.equilibria.seated_holds or not a.floats:
        return math.nan
    return a.floats[0].mode.growth_rate


def boundaries(at: Callable[[float], Setting], grid: np.ndarray) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Lift-off and Hopf points along one parameter [its unit], refined by Brent's method.

    Parameters
    ----------
    at : callable
        Parameter value -> Setting.
    grid : ndarray
        Increasing parameter values to scan.

    Returns
    -------
    lift_off : where the seated margin changes sign.
    hopf : where the lowest float's growth rate changes sign. The float is born at lift-off with the
        squeeze film's damping, and its stable window above lift-off can be far narrower than the
        grid, so the stretch from each lift-off to the next grid value is searched as well.
    """
    def margin(v: float) -> float:
        return equilibria(at(v), n_scan=0).seated.margin

    def growth(v: float) -> float:
        return lowest_float_growth(at(v))

    grid = np.asarray(grid, float)
    scans = [analyse(at(float(v))) for v in grid]
    margins = [a.equilibria.seated.margin for a in scans]
    sig = [math.nan if a.equilibria.seated_holds or not a.floats else a.floats[0].mode.growth_rate for a in scans]
    lift_off: list[float] = []
    hopf: list[float] = []
    span = float(grid[-1] - grid[0]) if grid.size > 1 else 1.0
    for k in range(grid.size - 1):
        a, b = float(grid[k]), float(grid[k + 1])
        ga, gb = sig[k], sig[k + 1]
        if margins[k] * margins[k + 1] < 0:
            v0 = float(brentq(margin, a, b, xtol=1e-10 * span))
            lift_off.append(v0)
            # just on the floating side of lift-off (where the margin is negative)
            for rel in (1e-7, 1e-6, 1e-5, 1e-4):  # the first float the lift scan resolves (z >= 1 nm)
                edge = v0 + rel * span if margins[k + 1] < 0 else v0 - rel * span
                g_edge = growth(edge)
                if math.isfinite(g_edge):
                    break
            other = b if margins[k + 1] < 0 else a
            g_other = gb if margins[k + 1] < 0 else ga
            if math.isfinite(g_edge) and math.isfinite(g_other) and g_edge * g_other < 0:
                lo_, hi_ = min(edge, other), max(edge, other)
                hopf.append(float(brentq(growth, lo_, hi_, xtol=1e-8 * span)))
        elif math.isfinite(ga) and math.isfinite(gb) and ga * gb < 0:
            hopf.append(float(brentq(growth, a, b, xtol=1e-8 * span)))
    return tuple(lift_off), tuple(hopf)


__all__ = ["StabilityAnalysis", "analyse", "boundaries", "lowest_float_growth"]
