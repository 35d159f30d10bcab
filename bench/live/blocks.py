"""Runs as a sequence of analyser blocks: what the stand hands on as it runs, and what the live view shows.

A :class:`Block` holds, for every signal, the samples delivered in [start, end), in SI
(those whose times fall in it; a slow reading that averages an interval is delivered
when its interval ends), with the signal's own rate and start offset, so slow and fast channels travel
side by side unresampled, as in the run file. :func:`blocks_from_acquisition` takes
them from the stand while it simulates (:class:`bench.stand.acquisition.Acquisition`),
:func:`blocks_from_file` cuts any run file (read by :mod:`analysis.runfiles.reader`) with
:func:`cut_blocks`. Channels are converted to SI exactly as the analysis reader
does (the stored numbers as float64 times one factor), so what is shown equals what is
analysed. No rerun here: that is :mod:`bench.live.stream`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

import h5py
import numpy as np

from analysis.base.units import si_samples
from analysis.runfiles.hdf5_limits import check_budget
from analysis.runfiles.reader import SETTINGS_SI_UNITS, read_budget_bytes, read_run, sample_rate_problem
from bench.device.model import STATE_NAMES, STATE_UNITS
from bench.stand.limits import DEFAULT_BLOCK_SIZE

if TYPE_CHECKING:
    from analysis.base.channel import RecordedChannel
    from bench.stand.acquisition import Acquisition
    from bench.stand.running import StandBlock

MEASURED, TRUTH = "measured", "truth"
#: Which channel a true state is shown beside (by measurement word); others stand alone.
TRUTH_MEASUREMENT = {"lift": "displacement", "angular_velocity": "angular_velocity",
                     "supply_pressure": "pressure", "regulator_set_point": "pressure"}


@dataclass(frozen=True, kw_only=True, eq=False)
class Signal:
    """A stretch of one uniformly sampled signal, in SI.

    Attributes
    ----------
    kind : {"measured", "truth"}
        A recorded channel, or the model's true state.
    name, measurement, units : str
        Channel (or state) name, measurement word, SI unit of :attr:`data`.
    sample_rate : float
        [Hz].
    start_offset : float
        Time of the signal's sample 0 after the run's start_time [s].
    data : numpy.ndarray
        float64 samples [units].
    first : int
        Index of ``data[0]`` within the whole signal.
    """

    kind: str
    name: str
    measurement: str
    units: str
    sample_rate: float
    start_offset: float
    data: np.ndarray
    first: int = 0

    def times_ns(self) -> np.ndarray:
        """Sample times [ns after start_time], int64, from the sample index (no accumulated error)."""
        index = np.arange(self.first, self.first + self.data.size, dtype=np.float64)
        return np.rint((self.start_offset + index / self.sample_rate) * 1e9).astype(np.int64)


@dataclass(frozen=True, kw_only=True, eq=False)
class Block:
    """One analyser block: every signal's samples delivered in [start, end).

    Attributes
    ----------
    index : int
    start, end : float
        [s after start_time]; a live source delivers the block at ``end``.
    signals : tuple of Signal
        Measured channels (a slow channel's slice may be empty; a file's blocks cut it by
        sample time, the stand's deliver a reading when its interval is over).
    truth : tuple of Signal
        The model's true state, when the caller asked for it.
    """

    index: int
    start: float
    end: float
    signals: tuple[Signal, ...]
    truth: tuple[Signal, ...] = ()


@dataclass(frozen=True, kw_only=True)
class RunInfo:
    """What a recording says about its run: name, mode, start time, settings as (name, value, unit)."""

    name: str
    mode: str
    start_time: str
    settings: tuple[tuple[str, object, str | None], ...] = ()
    source: str = ""


@dataclass(eq=False)
class Blocks:
    """An iterator of blocks that also knows its run (:attr:`info`) and the true states it carries."""

    info: RunInfo
    blocks: Iterator[Block]
    truth: tuple[str, ...] = ()

    def __iter__(self) -> Iterator[Block]:
        return self.blocks


def cut_blocks(signals: Sequence[Signal], block_size: int, *, truth: Sequence[Signal] = ()) -> Iterator[Block]:
    """Cut whole signals into blocks of ``block_size`` samples of the fastest measured one.

    Block k spans [k, k+1) block periods; a sample goes to the block its time falls in, so
    every sample of every signal is in exactly one block, in order, whatever its rate and
    start offset. The blocks cover the measured signals; the last one takes all that is
    left (a truth table that runs past the record's end included).

    Raises
    ------
    ValueError
        ``block_size`` < 1 or no signals.
    """
    if not (isinstance(block_size, int) and block_size >= 1):
        raise ValueError(f"{block_size=} must be an integer >= 1")
    if not signals:
        raise ValueError("no signals to cut into blocks")
    rate = max(s.sample_rate for s in signals)
    period = block_size / rate
    last = max(s.start_offset + (s.data.size - 1) / s.sample_rate for s in signals)
    n_blocks = max(1, math.floor(last / period + 1e-9) + 1)
    for k in range(n_blocks):
        lo = -math.inf if k == 0 else k * period
        hi = math.inf if k == n_blocks - 1 else (k + 1) * period
        yield Block(index=k, start=k * period, end=min(hi, last + 1.0 / rate),
                    signals=tuple(_piece(s, lo, hi) for s in signals),
                    truth=tuple(_piece(s, lo, hi) for s in truth))


def _piece(s: Signal, lo: float, hi: float) -> Signal:
    first, stop = _index(s, lo), _index(s, hi)
    return replace(s, first=first, data=s.data[first:stop])


def _index(s: Signal, t: float) -> int:
    """First sample at or after time ``t`` (a sample on a block boundary opens the next block)."""
    if t == -math.inf:
        return 0
    if t == math.inf:
        return s.data.size
    return min(s.data.size, max(0, math.ceil((t - s.start_offset) * s.sample_rate - 1e-9)))


def measured_signals(channels: Sequence[RecordedChannel], block: StandBlock | None = None) -> tuple[Signal, ...]:
    """The stand block's samples of ``channels`` (the stand's channel list, or some of it), in SI.

    Converted by the reader's rule (:func:`analysis.base.units.si_samples`), so what is shown
    equals what the run file's analysis reads. Without ``block``: the channels' signals,
    empty (the layout before the first block).
    """
    signals = []
    for ch in channels:
        raw = np.empty(0) if block is None else block.data[ch.name]
        units, data = si_samples(raw, ch.measurement, ch.units, ch.sensitivity)
        signals.append(Signal(kind=MEASURED, name=ch.name, measurement=ch.measurement, units=units,
                              sample_rate=float(ch.sample_rate), start_offset=float(ch.start_offset),
                              data=data, first=0 if block is None else block.first[ch.name]))
    return tuple(signals)


def blocks_from_acquisition(acquisition: Acquisition, *, truth: bool = False, name: str | None = None) -> Blocks:
    """The blocks of a run on the stand as they are acquired, channels in SI.

    Iterating the result drives the acquisition: each block is simulated when it is asked
    for. The analyser channels' slices are those of :func:`blocks_from_file` on the run's
    file; the manometer's readings come in the block in which their interval ends.

    Parameters
    ----------
    acquisition : bench.stand.acquisition.Acquisition
        Not yet iterated.
    truth : bool
        Also carry the model's true state and the regulator's set point.
    name : str, optional
        Recording name (default: "simulated run").
    """
    channels = acquisition.channels()
    fs = float(acquisition.settings.sample_rate)
    set_point = _truth_signal("regulator_set_point", "Pa", acquisition.table, acquisition.table_rate)

    def blocks() -> Iterator[Block]:
        for b in acquisition:
            signals = measured_signals(channels, b)
            states: tuple[Signal, ...] = ()
            if truth:
                states = tuple(replace(_truth_signal(n, u, b.truth[:, i], fs), first=b.truth_first)
                               for i, (n, u) in enumerate(zip(STATE_NAMES, STATE_UNITS, strict=True)))
                last = b.index == acquisition.n_blocks - 1
                states += (_piece(set_point, -math.inf if b.index == 0 else b.start, math.inf if last else b.end),)
            yield Block(index=b.index, start=b.start, end=b.end, signals=signals, truth=states)

    info = RunInfo(name=name or "simulated run", mode="simulated", start_time=acquisition.start_time,
                   settings=tuple(acquisition.settings.file_items(acquisition.device)), source="bench run")
    return Blocks(info=info, blocks=blocks())


def blocks_from_file(path: str | PathLike[str], block_size: int = DEFAULT_BLOCK_SIZE, *,
                     truth: bool = False) -> Blocks:
    """Blocks of any run file (simulated, measured, imported), read by :func:`analysis.runfiles.reader.read_run`.

    The file is read and checked before this returns, so a bad file fails here, not
    half-way through a stream. ``/entry/truth`` is opened only with ``truth=True`` and
    only if the file has it; a state whose rate the file does not state is left out.

    Raises
    ------
    analysis.base.errors.RunFileError
        The file breaks the run-file contract.
    """
    run = read_run(path)
    signals = [Signal(kind=MEASURED, name=c.name, measurement=c.measurement, units=c.units,
                      sample_rate=c.sample_rate, start_offset=c.start_offset, data=c.data)
               for c in run.channels.values()]
    # the truth shares the reading budget with the channels it accompanies
    room = read_budget_bytes() - sum(c.data.nbytes for c in run.channels.values())
    states = _file_truth(Path(path), room) if truth else ()
    info = RunInfo(name=Path(path).stem, mode=run.mode, start_time=run.start_time,
                   settings=tuple((k, v, SETTINGS_SI_UNITS[k]) for k, v in run.settings.items()),
                   source=str(path))
    return Blocks(info=info, blocks=cut_blocks(signals, block_size, truth=states),
                  truth=tuple(s.name for s in states))


def _truth_signal(name: str, units: str, data: np.ndarray, rate: float) -> Signal:
    return Signal(kind=TRUTH, name=name, measurement=TRUTH_MEASUREMENT.get(name, name), units=units,
                  sample_rate=float(rate), start_offset=0.0, data=np.ascontiguousarray(data, dtype=np.float64))


def _file_truth(path: Path, budget: int) -> tuple[Signal, ...]:
    """The 1-D states under /entry/truth with a unit and a physical rate (@dt, or truth/sample_rate).

    Refused (:class:`analysis.base.errors.RunFileError`) when they take more than ``budget`` [bytes]
    once read as float64, before any is read (the reader has checked that they are backed).
    """
    with h5py.File(path, "r") as h5:
        group = h5.get("entry/truth")
        if not isinstance(group, h5py.Group):
            return ()
        rate = group.get("sample_rate")
        rate = float(rate[()]) if isinstance(rate, h5py.Dataset) and rate.ndim == 0 else None
        kept = [(name, ds) for name, ds in group.items()
                if isinstance(ds, h5py.Dataset) and ds.ndim == 1 and ds.size and ds.dtype.kind == "f"]
        check_budget(sum(ds.size for _, ds in kept) * 8, "entry/truth", path, budget, "truth")
        states = []
        for name, ds in kept:
            units = ds.attrs.get("units")
            dt = float(ds.attrs["dt"]) if "dt" in ds.attrs else None
            fs = (1.0 / dt if dt else math.nan) if dt is not None else rate
            if units is None or fs is None or sample_rate_problem(fs) is not None:
                continue  # a state without a physical rate is left out, as one without a rate
            units = units.decode() if isinstance(units, bytes) else str(units)
            states.append(_truth_signal(name, units, ds[()], fs))
    return tuple(states)
