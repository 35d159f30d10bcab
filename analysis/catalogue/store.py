"""The catalogue's database: one SQLite file beside the runs it lists, a cache of their entries.

SQLite (Python's standard library) because the catalogue is a few hundred rows of one folder that
several processes may write at once (a sweep's workers, an ``analyze`` beside a ``runs``): its
write-ahead log lets readers go on while one writer commits, each update is one transaction, and a
writer that finds the file locked waits (:data:`BUSY_TIMEOUT_S`) instead of failing. Nothing in it
is not also in the files: a damaged database is deleted and rebuilt, one of another schema
version dropped, and where the folder cannot hold one (read-only) the catalogue lives in memory
for the one listing.

Each row is a file's name, its stamp and its :class:`~analysis.catalogue.entries.Entry` as JSON;
filters and sorting are done in Python on the listing (:mod:`analysis.catalogue.where`), so no
user text ever reaches SQL.
"""

from __future__ import annotations

import contextlib
import json
import sqlite3
from collections.abc import Iterable
from pathlib import Path

from analysis.catalogue.entries import Entry

#: The database's name in the folder it catalogues (its write-ahead log and index beside it,
#: ``-wal`` and ``-shm``, while it is open).
DB_NAME = ".vibrobench-runs.sqlite"
DB_FILES = (DB_NAME, f"{DB_NAME}-wal", f"{DB_NAME}-shm")
#: The schema's version (``PRAGMA user_version``): a database of another is dropped and rebuilt.
SCHEMA_VERSION = 1
#: How long a writer waits for another's transaction to end [s].
BUSY_TIMEOUT_S = 30.0
_SCHEMA = ("CREATE TABLE IF NOT EXISTS runs (name TEXT PRIMARY KEY, size INTEGER NOT NULL, "
           "mtime_ns INTEGER NOT NULL, sha256 TEXT NOT NULL, entry TEXT NOT NULL)")


class Store:
    """The entries of one folder, in its database file or (where it cannot have one) in memory.

    Use :meth:`open`; close it (or use it as a context manager) when done.

    Attributes
    ----------
    folder : pathlib.Path
    kept : bool
        Whether the entries are kept in the folder's database (False: in memory, for this listing only).
    note : str or None
        Why they are not kept, or that a damaged database was rebuilt.
    """

    def __init__(self, folder: Path, db: sqlite3.Connection, kept: bool, note: str | None) -> None:
        self.folder, self._db, self.kept, self.note = folder, db, kept, note

    @classmethod
    def open(cls, folder: Path, *, create: bool = True) -> Store | None:
        """The store of ``folder``: its database, created if ``create``; None if it has none and not ``create``.

        A database that is not one (damaged, truncated, another program's file of that name) is
        deleted and a new one created; a folder where none can be written gets an in-memory store.
        """
        path = folder / DB_NAME
        if not create and not path.is_file():
            return None
        note = None
        for attempt in range(2):
            try:
                return cls(folder, _connect(path), True, note)
            except sqlite3.OperationalError as exc:  # read-only folder or file, no space, locked too long
                if not create:
                    return None
                return cls(folder, _connect(":memory:"), False,
                           f"{folder}: the catalogue cannot be kept there ({exc}); listed from the files")
            except sqlite3.DatabaseError as exc:  # not a database (any more)
                if attempt or not create:
                    return None
                note = f"{path}: was damaged ({exc}); rebuilt from the files"
                for name in DB_FILES:
                    with contextlib.suppress(FileNotFoundError):
                        (folder / name).unlink()
        return None  # (not reached: the second attempt returns or raises)

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the database (the last to close it folds its log into it)."""
        self._db.close()

    def entries(self) -> dict[str, Entry]:
        """Every stored entry by file name; a row that does not read back is left out (and rebuilt)."""
        out = {}
        for name, text in self._db.execute("SELECT name, entry FROM runs"):
            try:
                entry = Entry.from_json(json.loads(text))
            except (ValueError, KeyError, TypeError):
                continue
            if entry.name == name:
                out[name] = entry
        return out

    def put(self, entries: Iterable[Entry]) -> None:
        """Store ``entries`` (replacing those of the same names), in one transaction."""
        rows = [(e.name, e.stamp.size, e.stamp.mtime_ns, e.stamp.sha256, json.dumps(e.to_json(), allow_nan=False))
                for e in entries]
        with _transaction(self._db):
            self._db.executemany("INSERT OR REPLACE INTO runs VALUES (?, ?, ?, ?, ?)", rows)

    def remove(self, names: Iterable[str]) -> None:
        """Forget the entries of ``names`` (files no longer in the folder), in one transaction."""
        with _transaction(self._db):
            self._db.executemany("DELETE FROM runs WHERE name = ?", [(n,) for n in names])


@contextlib.contextmanager
def _transaction(db: sqlite3.Connection):
    # IMMEDIATE: take the write lock at the start, so two writers queue rather than deadlock
    db.execute("BEGIN IMMEDIATE")
    try:
        yield
    except BaseException:
        db.execute("ROLLBACK")
        raise
    db.execute("COMMIT")


def _connect(path: Path | str) -> sqlite3.Connection:
    """A connection with the schema in place (autocommit: transactions are explicit)."""
    db = sqlite3.connect(path, timeout=BUSY_TIMEOUT_S, isolation_level=None)
    try:
        if path != ":memory:":
            db.execute("PRAGMA journal_mode=WAL")
        if _version(db) != SCHEMA_VERSION:
            with _transaction(db):
                # again under the write lock: another process may have just created it, rows and all
                if _version(db) != SCHEMA_VERSION:
                    db.execute("DROP TABLE IF EXISTS runs")
                    db.execute(_SCHEMA)
                    db.execute(f"PRAGMA user_version = {SCHEMA_VERSION:d}")
        db.execute("SELECT count(*) FROM runs").fetchone()  # a damaged table fails here, not later
    except BaseException:
        db.close()
        raise
    return db


def _version(db: sqlite3.Connection) -> int:
    (version,) = db.execute("PRAGMA user_version").fetchone()
    return int(version)
