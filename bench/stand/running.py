"""The stand while it runs: blocks without a fixed end, settings turned while the lid moves.

:class:`RunningStand` is the block-wise stand (device state, the instruments' and the
analyser's stream state carried from block to block) with the regulator's set point as a
stream (:class:`bench.stand.supply.SetPointStream`): the integrator reads a window of the
set-point table that moves on with the run, so nothing grows with run time but what the
caller keeps. The operator's set point follows a :class:`bench.stand.schedule.Schedule`,
which :meth:`RunningStand.set_pressure` and :meth:`RunningStand.set_tightening` change while it
runs; the regulator follows with its own lag and slew, the screw at the rate an operator turns it,
and nothing restarts from rest. The fixed-duration
:class:`bench.stand.acquisition.Acquisition` is this stand stopped after its duration.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import datetime
from typing import TYPE_CHECKING

import numpy as np

from bench.device.model import GRAVITY, N_STATE, P_PRELOAD, P_TIGHT, STATE_NAMES, SupplyLine, initial_state, pack
from bench.device.params import Device
from bench.device.solver import DEFAULT_ATOL, Integrator
from bench.stand.limits import DEFAULT_BLOCK_SIZE, LIMITS
from bench.stand.schedule import TIGHTENING_RATE, Schedule, ScheduleError
from bench.stand.supply import SetPointStream, table_length

if TYPE_CHECKING:
    from analysis.base.channel import RecordedChannel
    from bench.stand.instruments import FrontEndInput, Instruments, RunningInstrument
    from bench.stand.settings import RunSettings

def model_start(settings: RunSettings, device: Device, line: SupplyLine,
                p_start: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The initial state, the packed parameters and the absolute tolerances of a run, on its hose if it has one.

    The lid seated and still, the chamber at Patm, the line (every node of the hose, its flows 0)
    charged to ``p_start`` [Pa]; without a hose, exactly the model's own start and parameters.
    """
    params = pack(device, settings.operating_point(), line, SET_POINT_DT)
    y0 = initial_state(device, p_start)
    hose = settings.hose()
    if hose is None:
        return y0, params, DEFAULT_ATOL
    from bench.device import ladder

    params = ladder.pack_hose(params, device, hose)
    n = ladder.hose_segments(params)
    return ladder.hose_state(y0, n), params, ladder.hose_atol(DEFAULT_ATOL, n)



@dataclass(frozen=True, kw_only=True, eq=False)
class StandBlock:
    """What the stand delivered during one analyser block.

    Attributes
    ----------
    index : int
    start, end : float
        [s after start_time]: analyser samples k B .. (k+1) B - 1 of block k (the last block
        ends with the record).
    data : dict of str to ndarray
        Per channel, the samples delivered during the block, as recorded (record units):
        the analyser channels' samples with times in [start, end); the manometer's
        readings completed by ``end`` (a reading is made when its interval is over).
    first : dict of str to int
        Index of each ``data`` array's first sample within its channel.
    truth : ndarray (m, 6)
        The true state at the analyser's instants in [start, end), SI.
    truth_first : int
        Index of ``truth[0]`` at the analyser's rate.
    readings : dict of str to ndarray
        Per instrument that makes readings (the manometer), the block's readings in SI before
        the record's rounding (:attr:`supply_pressure_pa` is the manometer's).
    set_point : ndarray
        The regulator's set point [Pa] (no-flow output, ripple and noise included) every
        ``table_dt`` at the instants in [start, end) (the last block: to the table's end).
    set_point_first : int
        Index of ``set_point[0]`` in the set-point table.
    overload_counts : dict of str to int
        Overloaded samples per channel up to the block's end.
    """

    index: int
    start: float
    end: float
    data: dict
    first: dict
    truth: np.ndarray
    truth_first: int
    readings: dict = field(default_factory=dict)
    set_point: np.ndarray = field(default_factory=lambda: np.empty(0))
    set_point_first: int = 0
    #: Per channel, the samples counted as overloaded from the start to this block's end (a
    #: channel's ``overload_count`` as the record up to here would state it).
    overload_counts: dict = field(default_factory=dict)

    @property
    def supply_pressure_pa(self) -> np.ndarray:
        """The manometer's readings of ``data["supply_pressure"]`` in SI [Pa], before rounding to the record's unit."""
        return self.readings.get("supply_pressure", np.empty(0))


#: Spacing of the regulator's set-point table [s]: resolves its noise band (200 Hz) with margin.
SET_POINT_DT = 2.5e-4
#: Spacing of the screw's moves while the tightening changes [s]: at TIGHTENING_RATE a step of
#: 0.25 um, 2-13 mN of spring force (9.7-51 N/mm on lab) against a preload of 25-40 N.
SCREW_DT = 1.0e-3


class _Drawn:
    """A set-point table drawn whole ahead (a run of known length), taken as a stream."""

    def __init__(self, table: np.ndarray) -> None:
        self.table, self.produced = table, 0

    def take(self, n: int) -> np.ndarray:
        piece = self.table[self.produced:self.produced + n]
        self.produced += piece.size
        return piece


class TighteningScrew:
    """The spring's preload as the screw follows the schedule's tightening, at instants every :data:`SCREW_DT`.

    At each instant the screw moves toward the commanded tightening by at most
    :data:`bench.stand.schedule.TIGHTENING_RATE` x :data:`SCREW_DT`, and the packed vector's
    tightening and preload (M g + C H_z, :func:`bench.device.model.pack`'s expression) change
    there; instants come only while the screw has somewhere to go, so a fixed tightening costs
    nothing. The integrator's ``updates`` (:class:`bench.device.solver.Integrator`).
    """

    def __init__(self, schedule, device, tightening: float) -> None:
        self._schedule, self._device = schedule, device
        #: The tightening the screw has reached [m].
        self.applied = float(tightening)
        self._step = TIGHTENING_RATE * SCREW_DT

    def next_instant(self, t: float) -> float:
        """The first instant after ``t`` [s] at which the screw moves (inf: it never moves again)."""
        k = math.floor(t / SCREW_DT + 1e-9) + 1
        schedule = self._schedule()
        while True:
            tk = k * SCREW_DT
            if float(schedule.tightening_at(np.array([tk]))[0]) != self.applied:
                return tk
            start = schedule.tightening_moves_after(tk)
            if start == math.inf:
                return math.inf
            k = max(k + 1, math.floor(start / SCREW_DT + 1e-9) + 1)

    def apply(self, t: float, p: np.ndarray) -> None:
        """Move the screw at ``t`` [s] and write the new tightening and preload into ``p``."""
        target = float(self._schedule().tightening_at(np.array([t]))[0])
        gap = target - self.applied
        self.applied = target if abs(gap) <= self._step else self.applied + math.copysign(self._step, gap)
        p[P_TIGHT] = self.applied
        p[P_PRELOAD] = self._device.mass * GRAVITY + self._device.coefficients.spring_rate * self.applied


class RunningStand:
    """The stand, block by block, until it is stopped (or after ``duration``).

    Iterate it for :class:`bench.stand.running.StandBlock` s; stop by leaving the loop.
    Each block also carries the regulator's set point [Pa] over the block (``set_point``,
    every :data:`SET_POINT_DT`). Not a value object: the stand while it runs.

    Parameters
    ----------
    settings : RunSettings
        The settings at the start; ``settings.duration`` is used only with ``duration``.
    instruments : Instruments, optional
        Default: the lab's (or the ideal ones for ``settings.ideal``).
    schedule : Schedule, optional
        The operator's set point over time [Pa]; default ``settings.supply_pressure`` held.
    duration : float, optional
        Stop after this long [s], as a recording of that length ends (the last block
        flushes the filters); default: run until the caller stops.
    block_size : int
        Analyser samples per block.
    table : ndarray, optional
        The whole set-point table [Pa], drawn ahead (with ``duration``): what the
        fixed-duration acquisition hands in, so its noise keeps its scale (see
        :class:`bench.stand.supply.SetPointStream`).

    Raises
    ------
    SettingsError, ScheduleError, bench.device.profiles.ProfileError
        On construction. The iteration raises bench.device.solver.SolverError.
    """

    def __init__(self, settings: RunSettings, instruments: Instruments | None = None, *,
                 schedule: Schedule | None = None, duration: float | None = None,
                 block_size: int = DEFAULT_BLOCK_SIZE, table: np.ndarray | None = None) -> None:
        from bench.stand.instruments import StandSide, rows, stand_instruments, stream_rng
        from bench.stand.settings import SettingsError

        if not (isinstance(block_size, int) and not isinstance(block_size, bool) and block_size >= 1):
            raise SettingsError(f"block_size={block_size!r} must be an integer >= 1 (analyser samples)")
        if duration is not None and not (math.isfinite(duration) and duration > 0):
            raise SettingsError(f"{duration=} must be a positive duration [s]", setting="duration")
        instruments = stand_instruments(settings, instruments)
        analyser = instruments.analyser
        self.settings, self.block_size, self.duration = settings, block_size, duration
        self.schedule = schedule if schedule is not None else Schedule.constant(settings.supply_pressure,
                                                                                settings.tightening)
        if abs(self.schedule.initial_tightening - settings.tightening) > 1e-9:  # m: beyond a unit conversion's ulp
            raise ScheduleError(f"the schedule starts at a tightening of {self.schedule.initial_tightening!r} m, "
                                f"the settings' is {settings.tightening!r} m")
        self.start_time = datetime.now().astimezone().isoformat(timespec="milliseconds")
        self.timings = {"model_s": 0.0, "instruments_s": 0.0}
        t0 = time.perf_counter()
        self.device = settings.device()
        supply = instruments.supply_for(settings)
        self.supply = supply
        self.table_dt = SET_POINT_DT
        if table is not None:
            self._source: _Drawn | SetPointStream = _Drawn(np.ascontiguousarray(table, dtype=np.float64))
        else:
            n_total = None if duration is None else table_length(duration, SET_POINT_DT)
            self._source = SetPointStream(supply, SET_POINT_DT, stream_rng(settings.seed, "supply"),
                                          command=self._command, n_total=n_total)
        self.fs_int = analyser.sample_rate * analyser.oversampling
        # the table's window: entries first .. first + size - 1 of the whole table
        self._window = self._source.take(table.size if table is not None else 2)
        self._window_first = 0
        self._screw = TighteningScrew(lambda: self.schedule, self.device, settings.tightening)
        y0, params, atol = model_start(settings, self.device, supply.line(), float(self._window[0]))
        self._integrator = Integrator(y0, params, self._window, math.inf if duration is None else duration,
                                      self.fs_int, atol=atol, updates=self._screw, hose=settings.hose() is not None)
        t1 = time.perf_counter()
        self.timings["model_s"] += t1 - t0
        # each instrument of the stand's list (bench.stand.instruments.INSTRUMENTS) realises its
        # unit from its own streams and observes the states it reads, block by block
        side = StandSide(settings=settings, analyser=analyser, fs_int=self.fs_int)
        listed = rows()
        self._running: tuple[RunningInstrument, ...] = tuple(row.start(instruments.unit(row), side) for row in listed)
        self._reads = tuple(tuple(STATE_NAMES.index(name) for name in row.reads) for row in listed)
        self.instruments = instruments.with_units({row.key: run.unit for row, run in zip(listed, self._running,
                                                                                         strict=True)})
        # Look-ahead [internal samples] for block k's last analyser sample: the anti-alias FIR's
        # half length, the longest hold-back of an instrument (the tachometer's), and one
        # output period of rounding.
        half = max((run.adc.half for run in self._running if run.adc is not None), default=0)
        self._ahead = half + max((run.lag for run in self._running), default=0) + analyser.oversampling
        self.n_out = -(-self._integrator.n_samples // analyser.oversampling)
        self._started = False
        self._stats: dict = {}
        self.timings["instruments_s"] += time.perf_counter() - t1

    # -- the operator's settings -------------------------------------------------------------

    def _command(self, t: np.ndarray) -> np.ndarray:
        return self.schedule.pressure_at(t)

    @property
    def next_table_time(self) -> float:
        """The first instant [s] whose set point the regulator has not yet produced: where a change takes effect."""
        return self._source.produced * SET_POINT_DT

    def set_pressure(self, supply_pressure: float, ramp_s: float = 0.0) -> float:
        """Turn the regulator to ``supply_pressure`` [Pa] over ``ramp_s`` [s] from now; returns when [s].

        The change starts at :attr:`next_table_time` and is kept in :attr:`schedule`, so the
        record of the run holds it (and the same schedule replayed gives the same run).

        Raises
        ------
        ScheduleError
            The pressure is outside the stand's range, or the stand's set point was drawn ahead.
        """
        if isinstance(self._source, _Drawn):
            raise ScheduleError("this stand's set point was drawn ahead for its whole duration; "
                                "it cannot be turned while it runs")
        lo, hi = LIMITS["supply_pressure"]
        if not (math.isfinite(supply_pressure) and lo <= supply_pressure <= hi):
            raise ScheduleError(f"supply_pressure={supply_pressure!r} Pa is outside the stand's range [{lo:g}, {hi:g}]")
        if not (math.isfinite(ramp_s) and ramp_s >= 0):
            raise ScheduleError(f"{ramp_s=} must be a duration >= 0 [s]")
        at = self.next_table_time
        self.schedule = self.schedule.changed_at(at, supply_pressure=supply_pressure, ramp_s=ramp_s)
        return at

    def set_tightening(self, tightening: float, ramp_s: float = 0.0) -> float:
        """Turn the screw to ``tightening`` [m] over ``ramp_s`` [s] (at most :data:`TIGHTENING_RATE`); returns when [s].

        The change starts at :attr:`next_table_time`, as :meth:`set_pressure`'s, and is kept in
        :attr:`schedule`.

        Raises
        ------
        ScheduleError
            The tightening is outside the stand's range, or the stand's settings were drawn ahead.
        """
        if isinstance(self._source, _Drawn):
            raise ScheduleError("this stand's settings were drawn ahead for its whole duration; "
                                "they cannot be changed while it runs")
        if not (math.isfinite(ramp_s) and ramp_s >= 0):
            raise ScheduleError(f"{ramp_s=} must be a duration >= 0 [s]")
        at = max(self.next_table_time, self._integrator.time)
        self.schedule = self.schedule.changed_at(at, tightening=tightening, ramp_s=ramp_s)
        self._integrator.reschedule()
        return at

    @property
    def tightening(self) -> float:
        """The tightening the screw has reached [m]."""
        return self._screw.applied

    @property
    def regulator_output(self) -> float | None:
        """The regulator's regulated set point at the last entry produced [Pa] (without ripple and noise)."""
        return getattr(self._source, "output", None)

    # -- running ------------------------------------------------------------------------------

    @property
    def simulated_s(self) -> float:
        """How far the model has been integrated [s]: a block's end plus the look-ahead."""
        return self._integrator.position / self.fs_int

    @property
    def table_rate(self) -> float:
        """Rate of the set-point table [Hz]."""
        return 1.0 / self.table_dt

    @property
    def n_blocks(self) -> int | None:
        """Blocks in the run (None: no end)."""
        if self.duration is None:
            return None
        return max(1, -(-self.n_out // self.block_size))

    def __iter__(self) -> Iterator[StandBlock]:
        if self._started:
            raise RuntimeError("a stand is iterated once")
        self._started = True
        return self._blocks()

    def _cover(self, stop: int, entry: int) -> None:
        """Move the table's window on so that it holds what the steps up to internal sample ``stop`` read.

        And the entries from ``entry`` on, which the next block hands on.
        """
        if isinstance(self._source, _Drawn):
            return  # the whole table is the window
        rate = 1.0 / SET_POINT_DT
        # a step reaches at most h_max past the last grid point it fills
        need = int((stop / self.fs_int + self._integrator.h_max) * rate) + 3
        if self.duration is not None:  # a run of known length ends with its table (two entries beyond)
            total = table_length(self.duration, SET_POINT_DT)
            need = total if stop >= self._integrator.n_samples else min(need, total)
        keep = max(self._window_first, min(entry, int(self._integrator.time * rate) - 1))
        have = self._window_first + self._window.size
        new = self._source.take(need - have) if need > have else np.empty(0)
        self._window = np.concatenate([self._window[keep - self._window_first:], new])
        self._window_first = keep
        self._integrator.set_table(self._window, keep)

    def _set_point_piece(self, lo_s: float, hi_s: float, first: int) -> tuple[np.ndarray, int]:
        """The table entries at times in [lo_s, hi_s) from entry ``first`` on, and the next entry's index."""
        end = self._window_first + self._window.size
        stop = end if hi_s == math.inf else min(end, max(first, math.ceil(hi_s / SET_POINT_DT - 1e-9)))
        lo = first - self._window_first
        return self._window[lo:stop - self._window_first].copy(), stop

    def _blocks(self) -> Iterator[StandBlock]:

        d, b = self.instruments.analyser.oversampling, self.block_size
        fs = self.settings.sample_rate
        pending = {run.name: np.empty(0) for run in self._running if run.adc is not None}
        delivered = {run.name: 0 for run in self._running}
        pending_truth, truth_done = np.empty((0, N_STATE)), 0
        entry = 0
        n_blocks = self.n_blocks
        for k in itertools.count() if n_blocks is None else range(n_blocks):
            last = k == (n_blocks or 0) - 1
            hi = self.n_out if last else (k + 1) * b
            t0 = time.perf_counter()
            j0 = self._integrator.position
            stop = self._integrator.n_samples if last else hi * d + self._ahead
            self._cover(stop, entry)
            y = self._integrator.advance(stop)
            t1 = time.perf_counter()
            data, readings = {}, {}
            for run, reads in zip(self._running, self._reads, strict=True):
                output, got_readings = run.push(tuple(y[i] for i in reads), last)
                if got_readings is not None:
                    readings[run.name] = got_readings
                if run.adc is None:
                    data[run.name] = output  # a digital instrument's record
                    continue
                got = run.adc.push(output)
                if last:
                    got = np.concatenate([got, run.adc.finish()])
                have = np.concatenate([pending[run.name], got]) if pending[run.name].size else got
                keep = hi - delivered[run.name]
                data[run.name], pending[run.name] = have[:keep], have[keep:]
            first = dict(delivered)
            for name in delivered:
                delivered[name] += data[name].size
            # the truth at the analyser's instants: internal samples that are multiples of d
            states = y[:, -j0 % d::d].T
            states = np.concatenate([pending_truth, states]) if pending_truth.size else states
            truth, pending_truth = np.ascontiguousarray(states[:hi - truth_done]), states[hi - truth_done:]
            set_point, next_entry = self._set_point_piece(k * b / fs, math.inf if last else hi / fs, entry)
            block = StandBlock(index=k, start=k * b / fs, end=hi / fs, data=data, first=first,
                               truth=truth, truth_first=truth_done, readings=readings,
                               set_point=set_point, set_point_first=entry, overload_counts=self._overload_counts())
            entry = next_entry
            truth_done += truth.shape[0]
            self.timings["model_s"] += t1 - t0
            self.timings["instruments_s"] += time.perf_counter() - t1
            yield block
        self._stats = {**self._integrator.stats, "internal_rate_hz": self.fs_int}

    @property
    def solver_stats(self) -> dict:
        """The integrator's statistics (steps, rejected, evaluations) and its rate (so far, while it runs)."""
        return self._stats or {**self._integrator.stats, "internal_rate_hz": self.fs_int}

    def channels(self, records: dict | None = None) -> tuple[RecordedChannel, ...]:
        """The stand's channels, one per listed instrument: recorded data when given, else empty (the layout before a run).

        ``records`` maps a channel's name to its record joined from the blocks (see :meth:`kept`).
        """
        counts = self._overload_counts()
        return tuple(run.channel(None if records is None else records[run.name], counts[run.name])
                     for run in self._running)

    def front_end(self) -> tuple[tuple[str, FrontEndInput], ...]:
        """(channel name, its input on the front end) of each listed instrument that has one, in the list's order."""
        inputs = ((run.name, run.front_end()) for run in self._running)
        return tuple((name, spec) for name, spec in inputs if spec is not None)

    def _overload_counts(self) -> dict[str, int]:
        """Overloaded samples per channel so far."""
        return {run.name: run.overload_count() for run in self._running}

    def kept(self, block: StandBlock) -> dict[str, np.ndarray]:
        """Per channel, what a finished record keeps of ``block`` (the analyser's samples [V], the gauge's readings [Pa])."""
        return {run.name: run.kept(block.data[run.name], block.readings.get(run.name)) for run in self._running}

    def record(self, records: dict[str, np.ndarray]) -> tuple[RecordedChannel, ...]:
        """The channels of a record the caller kept: per channel, the blocks' :meth:`kept` pieces joined."""
        return self.channels(records)
