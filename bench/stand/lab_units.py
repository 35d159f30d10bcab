"""The stand's settings in the lab's units, as the command line and the front end's REST resource take them.

One table says, for every setting an operator gives, its name with its unit
(``pressure_bar``) and its factor to SI, so the conversion is done once, here, for
every edge that takes lab units: ``bench run``'s options and ``bench serve``'s
``/vibrobench/settings`` resource.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the stand is imported when used: the command line imports this module at start
    from bench.stand.settings import RunSettings

from analysis.base.units import M_PER_MM, PA_PER_BAR, RAD_PER_DEG

#: lab name -> (RunSettings field, SI per lab unit; None: not a number)
LAB_FIELDS: dict[str, tuple[str, float | None]] = {
    "pressure_bar": ("supply_pressure", PA_PER_BAR),
    "tightening_mm": ("tightening", M_PER_MM),
    "hole_angle_deg": ("hole_angle", RAD_PER_DEG),
    "hole_radius_mm": ("hole_radius", M_PER_MM),
    "mass_kg": ("mass", 1.0),
    "duration_s": ("duration", 1.0),
    "sample_rate_hz": ("sample_rate", 1.0),
    "profile": ("profile", None),
    "seed": ("seed", None),
    "ideal": ("ideal", None),
    "hose_length_m": ("hose_length", 1.0),
    "hose_bore_mm": ("hose_bore", M_PER_MM),
}
#: Settings that may be None (the profile's value; for the hose's, no hose).
OPTIONAL = ("hole_radius_mm", "mass_kg", "hose_length_m", "hose_bore_mm")


def settings_from_lab(values: Mapping[str, object], base: RunSettings | None = None) -> RunSettings:
    """``base`` (default: the stand's defaults) with the settings in ``values`` replaced, lab units in.

    Parameters
    ----------
    values : mapping
        Lab names of :data:`LAB_FIELDS` to values (bar, mm, deg, kg, s, Hz, m; profile name,
        seed, ideal flag); ``hole_radius_mm`` and ``mass_kg`` may be None (the profile's), the
        hose's ``hose_length_m`` and ``hose_bore_mm`` None together (no hose).
    base : RunSettings, optional
        The settings kept where ``values`` says nothing.

    Raises
    ------
    SettingsError
        An unknown name, a value of the wrong type (named by its lab name), or a setting the
        stand refuses (named by its SI field: :func:`lab_message` says it in lab terms).
    """
    from bench.stand.settings import RunSettings, SettingsError

    changes: dict[str, Any] = {}
    for name, value in values.items():
        if name not in LAB_FIELDS:
            raise SettingsError(f"unknown setting {name!r}; valid: {', '.join(LAB_FIELDS)}", setting=name)
        field_name, factor = LAB_FIELDS[name]
        if value is None and name in OPTIONAL:
            changes[field_name] = None
        elif factor is not None:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise SettingsError(f"{name}={value!r} must be a number", setting=field_name)
            changes[field_name] = float(value) * factor
        elif name == "profile" and not isinstance(value, str):
            raise SettingsError(f"profile={value!r} must be a profile name or a .toml path", setting=field_name)
        elif name == "seed" and (isinstance(value, bool) or not isinstance(value, int)):
            raise SettingsError(f"seed={value!r} must be a non-negative integer", setting=field_name)
        elif name == "ideal" and not isinstance(value, bool):
            raise SettingsError(f"ideal={value!r} must be true or false", setting=field_name)
        else:
            changes[field_name] = value
    return replace(base or RunSettings(), **changes)


def settings_to_lab(settings: RunSettings) -> dict[str, object]:
    """The settings by lab name, in lab units (the inverse of :func:`settings_from_lab`)."""
    out: dict[str, object] = {}
    for name, (field_name, factor) in LAB_FIELDS.items():
        value = getattr(settings, field_name)
        out[name] = value / factor if factor is not None and value is not None else value
    return out


def lab_message(exc: Exception) -> str:
    """A stand's settings error with the lab name (and its factor to SI) of the setting at fault in front."""
    setting = getattr(exc, "setting", None)
    for name, (field_name, factor) in LAB_FIELDS.items():
        if setting == field_name and not str(exc).startswith(f"{name}="):
            unit = f" (x{factor:g} SI per lab unit)" if factor not in (None, 1.0) else ""
            return f"{name}{unit}: {exc}"
    return str(exc)
