"""Small, careful HDF5 accessors for the reader: every failure becomes a RunFileError.

h5py answers a damaged object header or a dangling link with OSError, KeyError or
RuntimeError depending on the case; these helpers turn all of them into a
:class:`analysis.base.errors.RunFileError` naming the file and the part.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from analysis.base.errors import RunFileError


def name_text(name: str | bytes) -> str:
    r"""An object's name as text, as every message prints it.

    h5py hands over a name that is not UTF-8 as bytes; those bytes become ``\xNN`` escapes, so
    ``--channel`` can name a channel the way the tables show it.
    """
    return name if isinstance(name, str) else name.decode("utf-8", "backslashreplace")


def child(group: h5py.Group, name: str | bytes, path: Path, kind: type) -> h5py.HLObject:
    """``group[name]``, which must exist and be a ``kind`` (h5py.Group or h5py.Dataset); ``name`` as h5py lists it."""
    part = f"{group.name.lstrip('/')}/{name_text(name)}".lstrip("/")
    try:
        obj = group.get(name)
    except (OSError, KeyError, RuntimeError) as exc:  # damaged object header or link
        raise RunFileError(path, part, f"unreadable ({exc})") from None
    if obj is None:
        raise RunFileError(path, part, "missing")
    if not isinstance(obj, kind):
        raise RunFileError(path, part, f"is not an HDF5 {kind.__name__.lower()}")
    return obj


def text(ds: h5py.Dataset, path: Path, part: str) -> str:
    """A scalar string dataset's value (variable- or fixed-length, bytes decoded as UTF-8)."""
    if ds.shape != ():  # read whole, an array's values could be any size
        raise RunFileError(path, part, f"must be one string, is an array of shape {ds.shape}")
    try:
        value = ds[()]
    except OSError as exc:
        raise RunFileError(path, part, f"unreadable ({exc})") from None
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, str):
        return _valid_text(value)
    raise RunFileError(path, part, f"is not a string (got {value!r})")


def _valid_text(value: str) -> str:
    """``value`` with the bytes h5py could not decode (kept as lone surrogates) replaced by U+FFFD.

    A lone surrogate cannot be written to a UTF-8 terminal: printing the name would be a traceback.
    """
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        return value.encode("utf-8", "surrogateescape").decode("utf-8", "replace")
    return value


def attr(obj: h5py.HLObject, name: str, default: object = None) -> object:
    """An attribute as a plain Python value (str, float, int, bool), or ``default``."""
    value = obj.attrs.get(name, default)
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, str):
        return _valid_text(value)
    if isinstance(value, np.ndarray) and value.size == 1:
        return value.reshape(-1)[0].item()
    if isinstance(value, np.generic):
        return value.item()
    return value


def number(obj: h5py.HLObject, name: str, path: Path, part: str, default=None) -> float:
    """A finite numeric attribute; ``default`` when absent (None: it is required)."""
    value: Any = attr(obj, name, default)
    if value is None:
        raise RunFileError(path, f"{part}/@{name}", "missing")
    try:
        result = float(value)
    except (TypeError, ValueError):
        raise RunFileError(path, f"{part}/@{name}", f"{value!r} is not a number") from None
    if not math.isfinite(result):
        raise RunFileError(path, f"{part}/@{name}", f"{result} is not finite")
    return result
