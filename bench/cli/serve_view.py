"""``bench serve --rrd/--connect``: each served measurement in rerun, as ``bench run --rrd/--connect`` shows a run.

The glue between the front end's measurement (:class:`bench.frontend.server.Observer`) and
the live view (:class:`bench.live.stream.LiveStream`): the same session as a run's
(:func:`bench.cli.run.live_session`: the sinks checked, the ``.rrd`` written atomically),
the same blocks (:func:`bench.live.blocks.measured_signals`: the channels the client
streams, in SI), the same layout, plus the operator's set points and a line per setting
turned while the stand runs.
"""

from __future__ import annotations

import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from analysis.base.units import BAR_PER_PA, MM_PER_M, PA_PER_BAR

#: A served measurement's derived values and spectrum are re-estimated once per this much run [s]:
#: its blocks are at most 100 ms (62.5 ms at 65536 Hz), and each estimate reads the latest 2 s, so
#: the view's cost per second of run stays bounded at any block size.
SERVED_DERIVED_EVERY_S = 0.25
#: Blocks whose latency a measurement's view keeps (its maximum is kept over all).
KEEP_BLOCKS = 4096


def numbered(path: Path, number: int) -> Path:
    """The file of measurement ``number``: ``path`` for the first, ``NAME-2.rrd``, ``NAME-3.rrd`` ... after."""
    return path if number == 1 else path.with_name(f"{path.stem}-{number}{path.suffix}")


class ServedView:
    """One served measurement streamed to rerun (a :class:`bench.frontend.server.Observer`).

    Parameters
    ----------
    number : int
        The measurement's number (names its recording and its ``.rrd``).
    plan : bench.frontend.module.MeasurementPlan
        What the client streams: its enabled channels are the ones shown.
    stand : RunningStand or Acquisition
        The stand the measurement streams.
    connect : str, optional
        A rerun viewer or server's gRPC URL.
    rrd : Path, optional
        The recording of the first measurement (:func:`numbered` for the next).
    force : bool
        Replace existing recordings.
    """

    def __init__(self, number: int, plan, stand, *, connect: str | None, rrd: Path | None, force: bool) -> None:
        from bench.cli.run import live_session
        from bench.live.stream import LiveStream, RunInfo, measured_signals

        streamed = {s.channel.name for s in plan.signals}
        self.channels = tuple(c for c in stand.channels() if c.name in streamed)
        self.rrd = None if rrd is None else numbered(rrd, number)
        self._session = ExitStack()
        rec = self._session.enter_context(live_session(view=False, connect=connect, rrd=self.rrd, force=force))
        settings = stand.settings
        info = RunInfo(name=f"served measurement {number}", mode="simulated", start_time=stand.start_time,
                       settings=tuple(settings.file_items(stand.device)), source="bench serve")
        self.live = LiveStream(rec, measured_signals(self.channels), info=info, operator=True, keep=KEEP_BLOCKS,
                               derived_every_s=SERVED_DERIVED_EVERY_S)
        self.started = time.perf_counter()
        self.live.log_event(0.0, f"measurement {number} starts at {settings.supply_pressure * BAR_PER_PA:.4f} bar, "
                                 f"tightening {settings.tightening * MM_PER_M:.3f} mm")

    def block(self, block, schedule) -> None:
        """Show one block, and the operator's set points at its end."""
        from bench.cli.run import rrd_guarded
        from bench.live.stream import Block, measured_signals

        shown = Block(index=block.index, start=block.start, end=block.end,
                      signals=measured_signals(self.channels, block))
        for piece in rrd_guarded([shown], self.rrd):  # a disk that fills mid-stream: said before rerun meets it
            self.live.send(piece, time.perf_counter())
        if schedule is not None:
            at = np.array([block.end])
            self.live.log_operator(block.end, float(schedule.pressure_at(at)[0]) / PA_PER_BAR,
                                   float(schedule.tightening_at(at)[0]) * MM_PER_M)

    def turned(self, at_s: float, settings) -> None:
        """A line in the settings log at the instant the change takes effect."""
        self.live.log_event(at_s, f"regulator turned to {settings.supply_pressure * BAR_PER_PA:.4f} bar, screw to "
                                  f"{settings.tightening * MM_PER_M:.3f} mm at {at_s:.3f} s of run")

    def close(self) -> str:
        """Flush and close the recording (the .rrd appears now); the line the server logs."""
        from bench.cli.run import live_report

        stats = self.live.stats(time.perf_counter() - self.started)
        self._session.close()
        return live_report(stats, self.rrd)

    def abandon(self) -> None:
        """Drop the recording (its temporary .rrd removed)."""
        try:
            self._session.__exit__(RuntimeError, RuntimeError("abandoned"), None)
        except Exception:  # noqa: BLE001 - already failing: the first failure was logged
            pass
