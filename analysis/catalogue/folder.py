"""A folder's catalogue kept up to date: the listing, and the hook a writer or an analysis calls.

:func:`catalogue` lists a folder's run files from its database and brings each entry up to date
first: a file whose size and modification time are those stored is taken as it is; one whose
stamp changed is hashed, and only a changed content is read and analysed again; an analysis by
another program version is redone; a file no longer there is forgotten. :func:`record` is the
hook of the writers (``bench run``, a sweep, ``bench import``) and of ``bench analyze``: it
updates the entry of one file where its folder has a catalogue, and never fails the work that
called it (the next listing corrects what it could not store).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import sqlite3
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from analysis.catalogue.entries import RUN_FILE_SUFFIXES, Entry, Stamp, analysed, describe, file_stamp, with_analysis
from analysis.catalogue.store import DB_NAME, Store

#: ``progress(i, n, name)``: before the i-th of n files (from 1) is read and analysed.
Progress = Callable[[int, int, str], None]


@dataclass(frozen=True)
class Listing:
    """A folder's entries, in file-name order, and what the catalogue has to say about itself.

    Attributes
    ----------
    folder : pathlib.Path
    entries : tuple of Entry
    updated : int
        Entries (re)built from their files for this listing [-].
    note : str or None
        The database was damaged and rebuilt, or could not be kept in the folder.
    """

    folder: Path
    entries: tuple[Entry, ...]
    updated: int
    note: str | None

    def rows(self) -> list[dict[str, Any]]:
        """Each entry's listing row (:meth:`analysis.catalogue.entries.Entry.row`), ``file`` under the folder."""
        return [e.row(self.folder) for e in self.entries]

    def _repr_html_(self) -> str:
        """A notebook's view of the folder (a sweep's, say): one row per file, ``bench runs``'s columns."""
        from analysis.base.html import table

        columns = ("file", "status", "pressure_bar", "tightening_mm", "hole_angle_deg", "oscillation", "frequency_hz",
                   "frequency_sigma_hz", "peak_to_peak_mm", "angular_velocity_rpm", "supply_pressure_bar", "reason")
        rows = [[Path(r["file"]).name if k == "file" else r[k] for k in columns] for r in self.rows()]
        return table(rows, header=columns, caption=f"{self.folder}: {len(self.entries)} files")


def run_file_names(folder: Path) -> list[str]:
    """The names of the run files in ``folder`` (by suffix, sorted; no hidden or temporary file)."""
    names = []
    with os.scandir(folder) as it:
        for item in it:
            if item.name.startswith(".") or not item.name.lower().endswith(RUN_FILE_SUFFIXES):
                continue
            with contextlib.suppress(OSError):  # vanished meanwhile
                if item.is_file():
                    names.append(item.name)
    return sorted(names)


def catalogue(folder: str | os.PathLike[str], *, analyse: bool = True, progress: Progress | None = None) -> Listing:
    """The up-to-date catalogue of ``folder`` (created beside its runs if it has none and holds runs).

    Parameters
    ----------
    folder : str or path-like
        A folder of run files.
    analyse : bool
        Analyse the files whose entry has no analysis by this program version (False: list
        settings and status only, and leave the analysis pending).
    progress : callable, optional
        Told before each file that is read and analysed (see :data:`Progress`).

    Raises
    ------
    NotADirectoryError, FileNotFoundError, PermissionError
        ``folder`` is not a folder that can be listed.
    """
    folder = Path(folder)
    names = run_file_names(folder)
    store = Store.open(folder, create=bool(names))  # a folder without runs is left without a database
    if store is None:
        return Listing(folder=folder, entries=(), updated=0, note=None)
    with store:
        note = store.note
        try:
            cached = store.entries()
        except sqlite3.DatabaseError as exc:  # damaged beyond its header: rebuilt by every listing until deleted
            note, cached = f"{folder / DB_NAME}: unreadable ({exc}); listed from the files", {}
        stale = [n for n in names if _needs_work(folder / n, cached.get(n), analyse)]
        done = {n: cached[n] for n in names if n in cached and n not in stale}
        for i, name in enumerate(stale):
            if progress is not None:
                progress(i + 1, len(stale), name)
            entry = _updated(folder / name, cached.get(name), analyse)
            if entry is not None:
                note = _stored(store, entry, note)
                done[name] = entry
        gone = [n for n in cached if n not in done]
        if gone:
            with contextlib.suppress(sqlite3.Error):
                store.remove(gone)
    return Listing(folder=folder, entries=tuple(done[n] for n in sorted(done)), updated=len(stale), note=note)


def record(path: str | os.PathLike[str], analysis: Mapping[str, Any] | None = None, *, create: bool = False,
           probe_first: bool = True) -> bool:
    """Bring ``path``'s entry in its folder's catalogue up to date; whether it was stored.

    Parameters
    ----------
    path : str or path-like
        A run file just written or analysed.
    analysis : Mapping, optional
        Its analysis by the pipeline's defaults (``RunAnalysis.to_dict()``); without it the entry's
        analysis is left to the next listing (or kept, if the content did not change).
    create : bool
        Create the folder's catalogue if it has none (a sweep's folder); else a folder without one
        is left without.
    probe_first : bool
        As :func:`analysis.runfiles.reader.read_run`'s: False only for a file this process just wrote.
    """
    path = Path(path)
    try:
        store = Store.open(path.parent, create=create)
        if store is None or not store.kept:
            if store is not None:
                store.close()
            return False
        with store:
            stamp = file_stamp(path)
            old = store.entries().get(path.name)
            entry = old if old is not None and old.stamp.sha256 == stamp.sha256 else None
            entry = describe(path, stamp, probe_first=probe_first) if entry is None else dataclasses.replace(
                entry, stamp=stamp)
            if analysis is not None and entry.status == "ok":
                entry = with_analysis(entry, analysis)
            store.put([entry])
        return True
    except Exception:  # noqa: BLE001 - a cache: the next listing rebuilds what this could not store
        return False  # (a full disk, a locked or read-only database, a bad VIBROBENCH_READ_BUDGET_MB ...)


def _needs_work(path: Path, entry: Entry | None, analyse: bool) -> bool:
    try:
        st = path.stat()
    except OSError:
        return entry is not None  # vanished: forgotten below (no work, but not kept as it was)
    return entry is None or not entry.stamp.same_stat(st) or (analyse and not _analysed(entry))


def _analysed(entry: Entry) -> bool:
    return entry.status != "ok" or entry.analysed_by == _program_version()


@functools.cache
def _program_version() -> str:
    """The program's version, looked up once per process (the package metadata is read from disk)."""
    from analysis.estimators.writeback import program_version

    return program_version()


def _updated(path: Path, entry: Entry | None, analyse: bool) -> Entry | None:
    """The entry of ``path`` brought up to date; None if the file vanished."""
    try:
        stamp = file_stamp(path)
    except FileNotFoundError:
        return None
    except OSError as exc:  # unreadable (permissions), or being written
        return Entry(name=path.name, stamp=Stamp(size=-1, mtime_ns=-1, sha256=""), status="damaged",
                     reason=f"file: cannot be read ({exc.strerror or exc})")
    if entry is None or entry.stamp.sha256 != stamp.sha256:
        entry = describe(path, stamp)
        if entry.status != "ok" and not path.exists():
            return None  # vanished while it was read
    else:  # touched or copied back: the same content, the same entry
        entry = dataclasses.replace(entry, stamp=stamp)
    if analyse and not _analysed(entry):
        if not path.exists():
            return None
        entry = analysed(entry, path)
    return entry


def _stored(store: Store, entry: Entry, note: str | None) -> str | None:
    """Store ``entry`` as soon as it is built (an interrupted rebuild keeps its progress)."""
    try:
        store.put([entry])
    except sqlite3.Error as exc:
        return note or f"{store.folder / DB_NAME}: cannot be updated ({exc}); listed from the files"
    return note


def runs_frame(*folders: str | os.PathLike[str], where: str | None = None, analyse: bool = True):
    """The catalogue of ``folders`` (default: the current one) as a pandas DataFrame, as ``bench runs --json``.

    Parameters
    ----------
    *folders : str or path-like
        Folders of run files; each keeps its catalogue (:func:`catalogue`).
    where : str, optional
        A filter of :mod:`analysis.catalogue.where`, e.g. ``"pressure_bar>1.5 and oscillation=sustained"``.
    analyse : bool
        As :func:`catalogue`'s.

    Returns
    -------
    pandas.DataFrame
        One row per file, a column per field of :data:`analysis.catalogue.entries.FIELDS` (lab units,
        named with them); NaN or None where unknown.

    Raises
    ------
    analysis.catalogue.where.WhereError
        ``where`` is not a filter of the grammar.
    """
    import pandas as pd

    from analysis.catalogue.entries import FIELDS
    from analysis.catalogue.where import matches, parse

    node = parse(where, FIELDS) if where is not None else None
    rows = [r for folder in (folders or (".",)) for r in catalogue(folder, analyse=analyse).rows()
            if node is None or matches(node, r)]
    return pd.DataFrame(rows, columns=list(FIELDS))
