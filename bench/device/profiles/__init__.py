"""Named devices as data: one TOML file per profile, every constant with its source.

A profile file has a ``[meta]`` table (name, description) and one table per
parameter group of :class:`bench.device.params.Device` (``gas``, ``geometry``,
``coefficients``, ``closures``), plus ``mass``. A constant is written either as a
bare number or as ``{ value = ..., source = "..." }`` so that its provenance
travels with it.
"""

from __future__ import annotations

import functools
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from types import MappingProxyType

from bench.device.params import Closures, Coefficients, Device, Gas, Geometry
from bench.errors import BadInput

PROFILE_DIR = Path(__file__).resolve().parent
_GROUPS = {"gas": Gas, "geometry": Geometry, "coefficients": Coefficients, "closures": Closures}


class ProfileError(BadInput, ValueError):
    """A profile name that does not exist, or a profile file that is malformed."""


@dataclass(frozen=True)
class Profile:
    """A device and where each of its constants comes from."""

    device: Device
    description: str
    sources: Mapping[str, str]
    path: Path


def available() -> tuple[str, ...]:
    """Names of the profiles shipped with the package."""
    return tuple(sorted(p.stem for p in PROFILE_DIR.glob("*.toml")))


def _unpack(group: str, table: dict, sources: dict[str, str], path: Path) -> dict:
    cls = _GROUPS[group]
    known = {f.name for f in fields(cls)}
    values = {}
    for key, raw in table.items():
        if key not in known:
            raise ProfileError(f"{path}: [{group}] has unknown key {key!r}; known: {', '.join(sorted(known))}")
        if isinstance(raw, dict):
            if "value" not in raw:
                raise ProfileError(f"{path}: [{group}].{key} needs a 'value'")
            values[key] = raw["value"]
            if "source" in raw:
                sources[f"{group}.{key}"] = str(raw["source"])
        else:
            values[key] = raw
        value = values[key]
        if group == "closures":
            if not isinstance(value, str):
                raise ProfileError(f"{key} = {value!r} must be a name (a string)")
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ProfileError(f"{key} = {value!r} must be a number")
    return values


def load(name_or_path: str | Path) -> Profile:
    """Load a profile by name (``"paper"``) or by the path of a TOML file.

    Raises
    ------
    ProfileError
        Unknown name (the message lists the valid ones) or malformed file.
    """
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = PROFILE_DIR / f"{name_or_path}.toml"
        if not path.is_file():
            raise ProfileError(f"unknown profile {str(name_or_path)!r}; valid: {', '.join(available())} or a .toml path")
    try:
        text = path.read_text()
    except OSError as exc:
        raise ProfileError(f"{path}: cannot read profile: {exc}") from None
    return _parse(text, path)


@functools.lru_cache(maxsize=64)
def _parse(text: str, path: Path) -> Profile:
    """The profile in ``text`` (read from ``path``).

    Cached by content: a sweep's thousand runs parse their profile once per process, while
    an edited file is read afresh.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{path}: cannot read profile: {exc}") from None
    if not data:
        raise ProfileError(f"{path}: the profile is empty (no constants); a profile needs its device's tables")
    meta = data.pop("meta", {})
    extra = set(meta) - {"name", "description"}
    if extra:
        raise ProfileError(f"{path}: [meta] has unknown keys {sorted(extra)} (device values go above [meta])")
    sources: dict[str, str] = {}
    kwargs = {}
    mass = data.pop("mass", None)
    if isinstance(mass, dict):
        sources["mass"] = str(mass.get("source", ""))
        mass = mass.get("value")
    if mass is not None and (isinstance(mass, bool) or not isinstance(mass, (int, float))):
        raise ProfileError(f"{path}: mass = {mass!r} must be a number")
    for group, table in data.items():
        if group not in _GROUPS:
            raise ProfileError(f"{path}: unknown table [{group}]; known: {', '.join(_GROUPS)}")
        try:
            kwargs[group] = _GROUPS[group](**_unpack(group, table, sources, path))
        except (TypeError, ValueError) as exc:
            raise ProfileError(f"{path}: [{group}]: {exc}") from None
    if mass is not None:
        kwargs["mass"] = mass
    try:
        device = Device(name=str(meta.get("name", path.stem)), **kwargs)
    except (TypeError, ValueError) as exc:
        raise ProfileError(f"{path}: {exc}") from None
    return Profile(device=device, description=str(meta.get("description", "")),
                   sources=MappingProxyType(sources), path=path)


def device_sha256(device: Device) -> str:
    """A hash of every constant of ``device``: a profile's content, not its name.

    A sweep keeps it in its manifest and every run file carries it, so a resumed sweep
    whose profile was edited is noticed (bench.studies.sweep_folder).
    """
    import hashlib
    import json
    from dataclasses import asdict

    text = json.dumps(asdict(device), sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()
