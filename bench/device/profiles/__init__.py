"""Named devices as data: one TOML file per profile, every constant with its source.

A profile file has a ``[meta]`` table (name, description) and one table per
parameter group of :class:`bench.device.params.Device` (``gas``, ``geometry``,
``coefficients``, ``closures``), plus ``mass``. A constant is written either as a
bare number or as ``{ value = ..., source = "..." }`` so that its provenance
travels with it.
"""

from __future__ import annotations

import functools
import os
import reprlib
import stat
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from types import MappingProxyType

from bench.device.params import Closures, Coefficients, Device, Gas, Geometry
from bench.errors import BadInput

PROFILE_DIR = Path(__file__).resolve().parent
#: The largest profile file read [bytes]: a shipped profile is under 10 KiB; a path that names
#: /dev/zero or a huge file is refused before it is read.
MAX_PROFILE_BYTES = 1 << 20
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


def _shown(value: object) -> str:
    """A profile's value in a message: its repr, shortened (a 10^5-element array is not echoed whole)."""
    return reprlib.repr(value)


def _not_a_table(path: Path, name: str, value: object, what: str) -> ProfileError:
    """The error for ``name``, which the profile gives as ``value`` where a table [name] belongs."""
    if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        given = f"an array of tables ([[{name}]])"
    else:
        given = _shown(value)
    return ProfileError(f"{path}: {name} is {given}, not a table [{name}] {what}")


def _number(name: str, value: object) -> None:
    """Refuse ``value`` unless it is a number a float can hold (TOML integers have no bound)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ProfileError(f"{name} = {_shown(value)} must be a number")
    try:
        float(value)
    except OverflowError:
        raise ProfileError(f"{name} = {_shown(value)} is too large for a number [SI]") from None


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
                raise ProfileError(f"{key} = {_shown(value)} must be a name (a string)")
        else:
            _number(key, value)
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
    return _parse(read_text(path), path)


def read_text(path: Path) -> str:
    """The text of the profile file ``path``, read only if it is a regular file of at most 1 MiB.

    A FIFO would block the read for good and ``/dev/zero`` would fill the memory: the file's
    type and size are checked before it is opened, and at most :data:`MAX_PROFILE_BYTES` + 1
    bytes are read (a file that grows meanwhile is still refused).

    Raises
    ------
    ProfileError
        Not a regular file, too large, unreadable, or not UTF-8.
    """
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode):
            raise ProfileError(f"{path}: cannot read profile: not a regular file")
        if info.st_size > MAX_PROFILE_BYTES:
            raise ProfileError(f"{path}: cannot read profile: {info.st_size} bytes, over the limit of "
                               f"{MAX_PROFILE_BYTES} bytes for a profile")
        # O_NONBLOCK: a file swapped for a FIFO after the check opens without waiting for a writer
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise ProfileError(f"{path}: cannot read profile: not a regular file")
            data = f.read(MAX_PROFILE_BYTES + 1)
    except OSError as exc:
        raise ProfileError(f"{path}: cannot read profile: {exc.strerror or exc}") from None
    if len(data) > MAX_PROFILE_BYTES:
        raise ProfileError(f"{path}: cannot read profile: over the limit of {MAX_PROFILE_BYTES} bytes for a profile")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProfileError(f"{path}: cannot read profile: byte {exc.start} is not UTF-8 (a profile is UTF-8 "
                           f"TOML)") from None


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
    except RecursionError:  # arrays or inline tables nested thousands deep: no profile is
        raise ProfileError(f"{path}: cannot read profile: values nested too deeply") from None
    if not data:
        raise ProfileError(f"{path}: the profile is empty (no constants); a profile needs its device's tables")
    meta = data.pop("meta", {})
    if not isinstance(meta, dict):
        raise _not_a_table(path, "meta", meta, "(name, description)")
    extra = set(meta) - {"name", "description"}
    if extra:
        raise ProfileError(f"{path}: [meta] has unknown keys {sorted(extra)} (device values go above [meta])")
    sources: dict[str, str] = {}
    kwargs = {}
    mass = data.pop("mass", None)
    if isinstance(mass, dict):
        sources["mass"] = str(mass.get("source", ""))
        mass = mass.get("value")
    if mass is not None:
        try:
            _number("mass", mass)
        except ProfileError as exc:
            raise ProfileError(f"{path}: {exc}") from None
    for group, table in data.items():
        if group not in _GROUPS:
            raise ProfileError(f"{path}: unknown table [{group}]; known: {', '.join(_GROUPS)}")
        if not isinstance(table, dict):  # `gas = 5`, or [[geometry]]: an array of tables
            raise _not_a_table(path, group, table, "of constants")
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
