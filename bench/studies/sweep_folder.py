"""A sweep owns its folder: a lock, its own files only, a manifest that says what it computes.

- **Lock.** ``.sweep.lock`` is held with ``flock`` for the sweep's life: a second sweep in
  the same folder refuses in one line. The kernel drops the lock when the process ends,
  however it ends, so a killed sweep never leaves the folder locked.
- **Own files.** A sweep's folder holds ``sweep.json``, ``journal.jsonl``, ``results.csv``,
  ``results.parquet``, ``map.png``, the lock, the catalogue of its runs (``.vibrobench-runs.sqlite``,
  a cache ``bench runs`` lists) and one run file per setting
  (``NNNN-<settings>.h5``). Anything else is foreign: the sweep refuses to start there
  without ``--force`` (and even then never touches it). Only temporary files of its own
  names (``.<name>.<pid>-<random>.tmp``) whose writer is gone are ever removed.
- **Manifest.** ``sweep.json`` (written atomically) holds every setting and a hash of the
  device the profile describes (its content, not its name). A resumed sweep whose profile
  changed refuses in one line; ``--restart`` starts the folder over.
"""

from __future__ import annotations

import fcntl
import json
import os
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

from analysis.base.atomic import atomic_target, is_temporary_of, remove_stale_temporaries
from analysis.catalogue.store import DB_FILES
from bench.errors import BadInput

MANIFEST = "sweep.json"
JOURNAL = "journal.jsonl"
LOCK = ".sweep.lock"
#: Files a sweep writes besides its run files (the folder's catalogue of runs among them, ``bench runs``).
OWN_FILES = (MANIFEST, JOURNAL, "results.csv", "results.parquet", "map.png", LOCK, *DB_FILES)


class FolderError(BadInput, ValueError):
    """A sweep folder that cannot be used as it is (the message says what to do)."""


@contextmanager
def locked(folder: Path) -> Iterator[None]:
    """Hold the folder's lock for the block; refuse at once if another sweep holds it.

    Raises
    ------
    FolderError
        Another process holds the lock.
    """
    fd = os.open(folder / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            raise FolderError(f"{folder} is in use by another sweep (pid {holder}); wait for it to end "
                              f"or choose another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        os.close(fd)  # closing drops the lock


def foreign_files(folder: Path, own_names: Iterable[str]) -> list[str]:
    """Names in ``folder`` that are neither the sweep's own files nor their temporaries."""
    own = set(OWN_FILES) | set(own_names)
    foreign = []
    for p in sorted(folder.iterdir()):
        if p.name in own or any(is_temporary_of(p, name) for name in own):
            continue
        foreign.append(p.name)
    return foreign


def remove_own_temporaries(folder: Path, own_names: Iterable[str]) -> int:
    """Remove the temporaries of the sweep's own files whose writer is gone; return how many."""
    return sum(remove_stale_temporaries(folder / name) for name in {*OWN_FILES, *own_names})


def read_manifest(folder: Path) -> dict | None:
    """The folder's manifest, None if it has none.

    Raises
    ------
    FolderError
        The manifest is damaged (the message says what to do).
    """
    path = folder / MANIFEST
    if not path.exists():
        return None
    try:
        manifest = json.loads(path.read_text())
    except (OSError, UnicodeError, json.JSONDecodeError) as exc:
        raise FolderError(f"{path} is damaged ({exc}); delete it and rerun to start the sweep over, "
                          f"or use --restart") from None
    if not isinstance(manifest, dict):
        raise FolderError(f"{path} is damaged (not a JSON object); use --restart to start the sweep over")
    return manifest


def write_manifest(folder: Path, manifest: Mapping) -> None:
    """Write ``sweep.json`` atomically."""
    with atomic_target(folder / MANIFEST) as tmp:
        tmp.write_text(json.dumps(manifest, indent=1, sort_keys=True))


def check_manifest(folder: Path, manifest: Mapping, found: Mapping) -> None:
    """Refuse a folder whose manifest describes another sweep, naming the difference.

    Raises
    ------
    FolderError
        The device (profile content) or a setting differs.
    """
    if found.get("profile_sha256") != manifest.get("profile_sha256") and \
            {k: v for k, v in found.items() if k != "profile_sha256"} == \
            {k: v for k, v in manifest.items() if k != "profile_sha256"}:
        raise FolderError(f"{folder}: profile {manifest.get('profile')!r} has changed since this sweep began "
                          f"(device hash {str(found.get('profile_sha256'))[:12]} then, "
                          f"{str(manifest.get('profile_sha256'))[:12]} now); use --restart to start over "
                          f"or another --out")
    if dict(found) != dict(manifest):
        keys = sorted(k for k in {*found, *manifest} if found.get(k) != manifest.get(k))
        raise FolderError(f"{folder} holds another sweep ({MANIFEST} differs in {', '.join(keys)}); "
                          f"choose another --out or use --restart")


def restart(folder: Path, own_names: Iterable[str]) -> None:
    """Remove the sweep's own files (never a foreign one) so that it starts over."""
    for name in {*OWN_FILES, *own_names} - {LOCK}:
        (folder / name).unlink(missing_ok=True)
