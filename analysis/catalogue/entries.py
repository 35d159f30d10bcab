"""One file's catalogue entry: what it is, its settings and channels, its analysis, its identity.

An :class:`Entry` is built from the file alone (:func:`describe`, then :func:`analysed`), so the
catalogue can always be rebuilt from its folder. Its listing row (:meth:`Entry.row`) is the reporting
edge: lab units there only, in field names that say them (:data:`FIELDS`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from analysis.base.errors import FileError, RunFileError
from analysis.base.units import SETTINGS_LAB_UNITS

if TYPE_CHECKING:
    from analysis.runfiles.reader import Run

#: A run file's name ends in one of these (as the importers and the writer take them).
RUN_FILE_SUFFIXES = (".h5", ".hdf5", ".nxs")
#: What a file in a catalogued folder is: a run file the reader takes, an HDF5 or other file the
#: reader refuses as damaged (truncated, a broken object), or a file that is no run file at all
#: (not HDF5, or HDF5 without the contract's ``/entry``).
STATUSES = ("ok", "damaged", "foreign")
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_HASH_CHUNK = 1 << 20

#: The listing's fields and their kind (``--where``, ``--sort``, the JSON and CSV keys), in order.
FIELDS: dict[str, str] = {
    "file": "text", "status": "text", "mode": "text", "start_time": "text",
    "pressure_bar": "number", "tightening_mm": "number", "hole_angle_deg": "number",
    "hole_radius_mm": "number", "mass_kg": "number", "duration_s": "number",
    "channels": "number", "measurements": "text",
    "oscillation": "text", "frequency_hz": "number", "frequency_sigma_hz": "number",
    "peak_to_peak_mm": "number", "peak_to_peak_sigma_mm": "number", "amplitude_mm": "number",
    "angular_velocity_rpm": "number", "angular_velocity_status": "text", "supply_pressure_bar": "number",
    "amplitude_sigma_mm": "number", "lower_bounds": "text", "displacement_channel": "text",
    "steady_start_s": "number", "fft_span_hz": "number", "fft_lines": "number", "fft_resolution_hz": "number",
    "max_duration_s": "number", "channel_frequencies_hz": "text", "analysis": "text", "size_bytes": "number", "sha256": "text", "reason": "text",
}
#: The fields of the run's settings (what an experiment varies), in :data:`FIELDS`.
SETTING_FIELDS = ("pressure_bar", "tightening_mm", "hole_angle_deg", "hole_radius_mm", "mass_kg", "duration_s")
#: Nominal settings: contract name -> (field, SI per lab unit).
_SETTINGS = {key: (name, per) for key, (name, _, per) in SETTINGS_LAB_UNITS.items()}
#: Figures of the analysis's JSON (:meth:`analysis.estimators.results.RunAnalysis.to_dict`) in the listing.
_RESULTS = ("oscillation", "frequency_hz", "frequency_sigma_hz", "peak_to_peak_mm", "peak_to_peak_sigma_mm",
            "amplitude_mm", "angular_velocity_rpm", "angular_velocity_status", "supply_pressure_bar",
            "amplitude_sigma_mm", "displacement_channel", "steady_start_s", "max_duration_s")


@dataclass(frozen=True, kw_only=True)
class Stamp:
    """A file's identity: size [bytes], modification time [ns] and SHA-256 of its content."""

    size: int
    mtime_ns: int
    sha256: str

    def same_stat(self, st: os.stat_result) -> bool:
        """Whether ``st`` has this stamp's size and modification time (then the content is taken as the same)."""
        return st.st_size == self.size and st.st_mtime_ns == self.mtime_ns


@dataclass(frozen=True, kw_only=True)
class Entry:
    """A catalogued file, SI inside.

    Attributes
    ----------
    name : str
        File name in its folder.
    stamp : Stamp
    status : str
        One of :data:`STATUSES`.
    reason : str or None
        Why the reader refused it (``part: reason``), or why the analysis failed; None for neither.
    mode, start_time : str or None
        The contract's ``/entry/mode`` and ``/entry/start_time`` (None unless ok).
    settings : Mapping[str, float]
        Nominal settings by contract name [SI]; NaN for a setting the file does not know.
    channels : tuple of (name, measurement, SI unit, sample rate [Hz], samples [-])
    analysis : Mapping or None
        The analysis's contract JSON (``RunAnalysis.to_dict()``); None when not analysed (yet).
    analysed_by : str or None
        The program version whose analysis it is (:func:`analysis.estimators.writeback.program_version`);
        an analysis by another is stale.
    """

    name: str
    stamp: Stamp
    status: str
    reason: str | None = None
    mode: str | None = None
    start_time: str | None = None
    settings: Mapping[str, float] = dataclasses.field(default_factory=dict)
    channels: tuple[tuple[str, str, str, float, int], ...] = ()
    analysis: Mapping[str, Any] | None = None
    analysed_by: str | None = None

    def to_json(self) -> dict[str, Any]:
        """A JSON-able dict (NaN settings as None) that :meth:`from_json` reads back."""
        d = dataclasses.asdict(self)
        d["settings"] = {k: None if math.isnan(v) else v for k, v in self.settings.items()}
        return d

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Entry:
        """The entry :meth:`to_json` wrote."""
        return cls(name=d["name"], stamp=Stamp(**d["stamp"]), status=d["status"], reason=d["reason"],
                   mode=d["mode"], start_time=d["start_time"],
                   settings={k: math.nan if v is None else float(v) for k, v in d["settings"].items()},
                   channels=tuple((str(n), str(m), str(u), float(r), int(s)) for n, m, u, r, s in d["channels"]),
                   analysis=d["analysis"], analysed_by=d["analysed_by"])

    def row(self, folder: str | os.PathLike[str] | None = None) -> dict[str, Any]:
        """The listing row: every field of :data:`FIELDS`, lab units, None where unknown.

        ``file`` is the name joined to ``folder`` when one is given.
        """
        row: dict[str, Any] = dict.fromkeys(FIELDS)
        row.update(file=str(Path(folder) / self.name) if folder is not None else self.name, status=self.status,
                   mode=self.mode, start_time=self.start_time, size_bytes=self.stamp.size,
                   sha256=self.stamp.sha256, reason=self.reason)
        if self.status != "ok":
            return row
        for name, (field, factor) in _SETTINGS.items():
            value = self.settings.get(name, math.nan)
            row[field] = None if math.isnan(value) else value / factor
        row["channels"] = len(self.channels)
        row["measurements"] = ",".join(dict.fromkeys(m for _, m, _, _, _ in self.channels))
        row["duration_s"] = max((n / rate for _, _, _, rate, n in self.channels), default=None)
        if self.analysis is None:
            row["analysis"] = "failed" if self.reason else "pending"
            return row
        row["analysis"] = "done"
        for key in _RESULTS:
            row[key] = self.analysis.get(key)
        row["lower_bounds"] = ",".join(self.analysis.get("lower_bounds") or ()) or None
        # each channel's strongest line, for a recording without a displacement (an accelerometer, a microphone)
        row["channel_frequencies_hz"] = ",".join(
            f"{name}={c['dominant_frequency_hz']:.6g}" for name, c in (self.analysis.get("channels") or {}).items()
            if isinstance(c, dict) and isinstance(c.get("dominant_frequency_hz"), int | float)) or None
        fft = self.analysis.get("fft") or {}
        row.update(fft_span_hz=fft.get("span_hz"), fft_lines=fft.get("lines"), fft_resolution_hz=fft.get("resolution_hz"))
        return row


def file_stamp(path: Path) -> Stamp:
    """``path``'s :class:`Stamp`, its content hashed in chunks.

    The stat is taken before and after hashing; a file written meanwhile raises, so a stamp never
    pairs one content's hash with another's size.

    Raises
    ------
    OSError
        The file vanished, cannot be read, or changed while it was hashed.
    """
    before = path.stat()
    digest = hashlib.sha256()
    with path.open("rb") as f:
        while chunk := f.read(_HASH_CHUNK):
            digest.update(chunk)
    after = path.stat()
    if (before.st_size, before.st_mtime_ns) != (after.st_size, after.st_mtime_ns):
        raise OSError(f"{path} changed while it was read")
    return Stamp(size=after.st_size, mtime_ns=after.st_mtime_ns, sha256=digest.hexdigest())


def describe(path: Path, stamp: Stamp, *, probe_first: bool = True) -> Entry:
    """The entry of ``path`` without analysis: its status and, for a run file, settings and channels.

    Only each channel's last sample is read (the channels' lengths are in their shapes).
    ``probe_first`` as :func:`analysis.runfiles.reader.read_run`'s: False only for a file the calling
    process has just written itself.
    """
    from analysis.runfiles.reader import read_run

    try:
        run = read_run(path, max_duration=1e-9, probe_first=probe_first)
    except RunFileError as exc:
        return Entry(name=path.name, stamp=stamp, status=_refused_status(path, exc),
                     reason=f"{exc.part}: {exc.reason}")
    return from_run(run, stamp)


def from_run(run: Run, stamp: Stamp) -> Entry:
    """The entry of a run file already read (its analysis not yet in it)."""
    channels = tuple((name, c.measurement, c.units, float(c.sample_rate), int(c.samples_recorded))
                     for name, c in run.channels.items())
    return Entry(name=Path(run.path).name, stamp=stamp, status="ok", mode=run.mode, start_time=run.start_time,
                 settings=dict(run.settings), channels=channels)


def analysed(entry: Entry, path: Path) -> Entry:
    """``entry`` with the analysis of ``path`` by the pipeline's defaults (or the reason it failed)."""
    from analysis.estimators.pipeline import analyze_file
    from analysis.estimators.writeback import program_version

    if entry.status != "ok":
        return entry
    try:
        result = analyze_file(path)
    except FileError as exc:
        reason = f"analysis: {exc.part}: {exc.reason}"
    except MemoryError:
        reason = "analysis: out of memory"
    except Exception as exc:  # noqa: BLE001 - one file's bug must not cost the listing of the others
        reason = f"analysis: {type(exc).__name__}: {exc}"
    else:
        return with_analysis(entry, result.to_dict())
    return dataclasses.replace(entry, analysis=None, reason=reason, analysed_by=program_version())


def with_analysis(entry: Entry, analysis: Mapping[str, Any]) -> Entry:
    """``entry`` with ``analysis`` (a ``RunAnalysis.to_dict()`` of its file by the pipeline's defaults)."""
    from analysis.estimators.writeback import program_version

    return dataclasses.replace(entry, analysis=dict(analysis), reason=None, analysed_by=program_version())


def _refused_status(path: Path, exc: RunFileError) -> str:
    """Damaged (an HDF5 file the reader could not read whole) or foreign (no run file at all)."""
    try:
        with path.open("rb") as f:
            head = f.read(len(HDF5_SIGNATURE))
    except OSError:
        return "damaged"
    if not head:
        return "damaged"  # named as a run file, and empty
    if head != HDF5_SIGNATURE:
        return "foreign"
    if exc.part == "entry" and exc.reason == "missing":
        return "foreign"  # an HDF5 file of another program
    return "damaged"
