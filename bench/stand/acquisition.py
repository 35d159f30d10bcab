"""The virtual stand: supply -> device -> instruments -> analyser -> channels.

:func:`simulate` is the Python API: :class:`RunSettings` in, :class:`SimulatedRun` out; the
run file and the CLI are layers over it. The settings are in :mod:`bench.stand.settings`, the
instruments and their seeded streams in :mod:`bench.stand.instruments`, the device's motion in
:mod:`bench.stand.motion`; the blocks come from the running stand (:mod:`bench.stand.running`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from analysis.base.channel import RecordedChannel
from bench.device.params import Device
from bench.stand.instruments import FrontEndInput, Instruments, stand_instruments, stream_rng
from bench.stand.limits import DEFAULT_BLOCK_SIZE
from bench.stand.running import SET_POINT_DT
from bench.stand.schedule import Schedule
from bench.stand.settings import RunSettings
from bench.stand.supply import SetPointStream, table_length


@dataclass(frozen=True, kw_only=True, eq=False)
class SimulatedRun:
    """A finished simulated acquisition: settings, channels and the true state.

    Not the reader's :class:`analysis.runfiles.reader.Run` (a file's contract content): this one
    holds what only the simulator knows (the device, the instruments, the truth, the solver's
    statistics); :func:`bench.stand.inmemory.analysis_run` gives the reader's view of it.
    """

    settings: RunSettings
    device: Device
    instruments: Instruments
    channels: tuple[RecordedChannel, ...]
    truth: np.ndarray          # (n, 6) state at the analyser's sample instants, SI
    truth_rate: float          # Hz
    set_point_table: np.ndarray
    table_dt: float
    start_time: str
    solver_stats: dict
    timings: dict
    schedule: Schedule | None = None


class Acquisition:
    """One run on the stand, acquired block by block as the model is integrated.

    The running stand (:class:`bench.stand.running.RunningStand`) stopped after
    ``settings.duration``, with the set-point table drawn ahead for that duration (so its
    noise is scaled by its own record, as it always was), keeping every block for the
    finished :class:`SimulatedRun`. The model advances one analyser block at a time (plus the few
    samples of look-ahead the zero-delay anti-alias filter and the tachometer's hold need);
    each segment goes through the instruments' streams at once, and the block is handed on:
    iterate the acquisition to watch it, call :meth:`run` for the finished :class:`SimulatedRun`.
    Every stage carries its state from block to block, so the run does not depend on the
    block size: ``Acquisition(s, block_size=B).run()`` is the same run for every B. Not a
    value object: it is the stand while it runs.

    Parameters
    ----------
    settings : RunSettings
    instruments : Instruments, optional
        Default: the lab's (or the ideal ones for ``settings.ideal``).
    block_size : int
        Analyser samples per block.
    schedule : bench.stand.schedule.Schedule, optional
        The operator's set point over the run [Pa] (default: ``settings.supply_pressure``
        held); the regulator follows it with its dynamics.

    Raises
    ------
    SettingsError, bench.device.profiles.ProfileError
        On construction. The iteration raises bench.device.solver.SolverError.
    """

    def __init__(self, settings: RunSettings, instruments: Instruments | None = None, *,
                 block_size: int = DEFAULT_BLOCK_SIZE, schedule: Schedule | None = None) -> None:
        from bench.stand.running import RunningStand

        t0 = time.perf_counter()
        instruments = stand_instruments(settings, instruments)
        supply = instruments.supply_for(settings)
        n = table_length(settings.duration, SET_POINT_DT)
        command = None if schedule is None else schedule.pressure_at
        table = SetPointStream(supply, SET_POINT_DT, stream_rng(settings.seed, "supply"), command=command,
                               n_total=n).take(n)
        t1 = time.perf_counter()
        self._stand = RunningStand(settings, instruments, schedule=schedule, duration=settings.duration,
                                   block_size=block_size, table=table)
        stand = self._stand
        stand.timings["model_s"] += t1 - t0
        self.settings, self.block_size, self.schedule = settings, block_size, stand.schedule
        self.start_time, self.timings = stand.start_time, stand.timings
        self.device, self.instruments, self.fs_int = stand.device, stand.instruments, stand.fs_int
        #: The regulator's set-point [Pa] every ``table_dt`` [s] from t = 0.
        self.table = table
        self.table_dt = SET_POINT_DT
        self.n_out = stand.n_out
        self._pieces: dict[str, list[np.ndarray]] = {channel.name: [] for channel in stand.channels()}
        self._truth_pieces: list[np.ndarray] = []
        self._started = False
        self._done = False

    @property
    def simulated_s(self) -> float:
        """How far the model has been integrated [s]: a block's end plus the look-ahead."""
        return self._stand.simulated_s

    @property
    def table_rate(self) -> float:
        """Rate of the set-point table [Hz]."""
        return 1.0 / self.table_dt

    @property
    def n_blocks(self) -> int:
        """Blocks in the run."""
        return max(1, -(-self.n_out // self.block_size))

    def __iter__(self):
        if self._started:
            raise RuntimeError("an acquisition is iterated once")
        self._started = True
        return self._blocks()

    def _blocks(self):
        for block in self._stand:
            for name, piece in self._stand.kept(block).items():
                self._pieces[name].append(piece)
            self._truth_pieces.append(block.truth)
            yield block
        self._done = True

    def run(self) -> SimulatedRun:
        """The finished run (acquiring the blocks not yet taken)."""
        if not self._started:
            for _ in self:
                pass
        elif not self._done:
            raise RuntimeError("the acquisition was not iterated to its end")
        channels = self._stand.record({name: np.concatenate(pieces) for name, pieces in self._pieces.items()})
        return SimulatedRun(settings=self.settings, device=self.device, instruments=self.instruments, channels=channels,
                   truth=np.concatenate(self._truth_pieces), truth_rate=self.settings.sample_rate,
                   set_point_table=self.table, table_dt=SET_POINT_DT, start_time=self.start_time,
                   solver_stats=self._stand.solver_stats, timings=dict(self.timings), schedule=self.schedule)

    def channels(self) -> tuple[RecordedChannel, ...]:
        """The run's channels, one per listed instrument (:data:`bench.stand.instruments.INSTRUMENTS`), empty.

        The layout before a run; :meth:`run` gives them recorded.
        """
        return self._stand.channels()


    def front_end(self) -> tuple[tuple[str, FrontEndInput], ...]:
        """(channel name, its input on the front end) of each listed instrument that has one."""
        return self._stand.front_end()


def simulate(settings: RunSettings, instruments: Instruments | None = None, *,
             block_size: int = DEFAULT_BLOCK_SIZE, schedule: Schedule | None = None) -> SimulatedRun:
    """Run the stand once, to the end (:class:`Acquisition` gives the blocks as they come).

    Parameters
    ----------
    settings : RunSettings
        The run's settings [SI]; the same settings and seed give bit-identical channels.
    instruments : Instruments, optional
        Default: the lab's (the ideal ones for ``settings.ideal``).
    block_size : int
        Analyser samples per block [samples]; the run does not depend on it.
    schedule : bench.stand.schedule.Schedule, optional
        The operator's set point over the run [Pa] (default ``settings.supply_pressure`` held).

    Returns
    -------
    SimulatedRun
        Channels as recorded (analyser channels in V with their sensitivities, the
        manometer in bar), the true state, the device and instruments as simulated.

    Raises
    ------
    SettingsError, bench.device.profiles.ProfileError, bench.device.solver.SolverError
    """
    return Acquisition(settings, instruments, block_size=block_size, schedule=schedule).run()
