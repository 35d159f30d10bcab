"""Every object of an HDF5 file once, in time linear in its objects, links and attributes.

The metadata probe (:mod:`analysis.runfiles.hdf5_probe`) and the reader's limits
(:mod:`analysis.runfiles.hdf5_limits`) both walk a whole file. libhdf5 opens a link or an attribute *by
index* by building the table of them all each time: a walk by index is quadratic, and 10 000
attributes on one group took the probe past its deadline. Here each group's links and each
object's attributes are listed in one iteration (``H5Literate``, ``H5Aiterate``) and the
members are opened by name, which is a B-tree look-up in the dense storage HDF5 uses for large
groups and attribute sets.

Only hard links are followed: a hard link's target is in the file by construction, and every
object any path of the file reaches without leaving it is reached so (a soft link names a path
of hard and soft links of the same file). Soft, external and user-defined links are reported,
never followed: an external link would open another file.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from h5py import h5, h5a, h5g, h5l, h5o


@dataclass(frozen=True)
class Link:
    """A link that is not a hard link, as found (never followed).

    Attributes
    ----------
    path : str
        The link's own path in the file, e.g. ``"/entry/channels/x"``.
    kind : int
        ``h5l.TYPE_SOFT`` (1), ``h5l.TYPE_EXTERNAL`` (64) or another user-defined class (65-255).
    target : str
        What it names: a path (soft), ``FILE:PATH`` (external), "" (user-defined).
    """

    path: str
    kind: int
    target: str


def name_of(raw: bytes) -> str:
    r"""An HDF5 name as text for a message, non-UTF-8 bytes replaced and control characters escaped.

    A newline in a name would split, or forge, the one ``error:`` line.

    >>> name_of(b"x\nerror: forged")
    'x\\nerror: forged'
    """
    text = raw.decode("utf-8", "replace")
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def walk(fid: Any) -> Iterator[tuple[str, Any]]:
    """Every object of a file reachable by hard links, once each, and every other link.

    Parameters
    ----------
    fid : h5py.h5f.FileID
        The open file (``h5py.File(...).id`` or ``h5py.h5f.open``).

    Yields
    ------
    (str, h5py ObjectID or Link)
        The path and the open object (a ``GroupID``, ``DatasetID`` or ``TypeID``), the root
        first; or the path and the :class:`Link` for a link that is not hard. A group whose
        link table or an object whose header cannot be read is passed over: the walk goes on
        with the rest (the reader names the damage if it reads that part).
    """
    root = h5o.open(fid, b"/")
    seen = {h5o.get_info(root).addr}
    yield "/", root
    todo: list[tuple[str, Any]] = [("/", root)]
    while todo:  # a stack, not recursion: a hostile file may nest groups without end
        prefix, group = todo.pop()
        try:
            links = _links(group)
        except Exception:  # noqa: BLE001 - a damaged link table: the other groups still count
            continue
        for raw, kind, address in links:
            path = prefix + name_of(raw)
            if kind != h5l.TYPE_HARD:
                yield path, Link(path=path, kind=kind, target=_target(group, raw, kind))
                continue
            if address in seen:  # a second hard link to an object already walked (or a cycle)
                continue
            seen.add(address)
            try:
                obj = h5o.open(group, raw)
            except Exception:  # noqa: BLE001 - a damaged object header: as above
                continue
            yield path, obj
            if isinstance(obj, h5g.GroupID):
                todo.append((path + "/", obj))


def _links(group: Any) -> list[tuple[bytes, int, int]]:
    """(name, link class, address for a hard link) of each link of ``group``, in one iteration."""
    found: list[tuple[bytes, int, int]] = []

    def each(raw: bytes, info: Any) -> None:
        found.append((raw, int(info.type), int(info.u) if info.type == h5l.TYPE_HARD else -1))

    group.links.iterate(each, info=True, order=h5.ITER_NATIVE)
    return found


def _target(group: Any, raw: bytes, kind: int) -> str:
    """What a soft or external link names ("" for another class, or when unreadable)."""
    try:
        value = group.links.get_val(raw)
    except Exception:  # noqa: BLE001 - a damaged link: its class is enough to judge it
        return ""
    if kind == h5l.TYPE_EXTERNAL and isinstance(value, tuple):
        return ":".join(name_of(bytes(v)) for v in value)
    return name_of(value) if isinstance(value, bytes) else ""


def attributes(obj: Any) -> list[tuple[bytes, int]]:
    """(name, size of the stored values [bytes]) of each attribute of ``obj``, in one iteration.

    The size is that of the values in the file: for a variable-length value (a string), its
    reference into the global heap, not the string.
    """
    found: list[tuple[bytes, int]] = []

    def each(raw: bytes, info: Any) -> None:
        found.append((raw, int(info.data_size)))

    h5a.iterate(obj, each, info=True, order=h5.ITER_NATIVE)
    return found
