"""Where a measurement's blocks come from: the one place ``bench serve`` asks the stand for them.

The server's measurement loop takes its :class:`bench.stand.StandBlock` s from
:func:`stand_source` and from nothing else. By default (``bench serve`` without
``--duration``) that is the running stand, :class:`bench.stand.running.RunningStand`: a
measurement streams until the client stops it, and the operator's settings turn its
regulator and screw while it runs. With ``--duration`` it is :class:`bench.stand.Acquisition`,
built for that long: the server ends the measurement when it runs out, and can record it
(docs/frontend.md, "A measurement's end").

What the server asks of a source: iterating it gives the blocks in order (each a
:class:`bench.stand.StandBlock` with ``end``, ``data`` and ``first``), made in a worker
thread one block ahead of the one being sent; ``run()`` gives the finished run for
``--record``, called only after the blocks ran out. A source without an end needs a
bounded backlog for a client that never connects (today's is at most 60 s of run) and a
record written as it goes: both are the server's to add when it lands.
"""

from __future__ import annotations

from bench.stand.acquisition import Acquisition
from bench.stand.running import RunningStand
from bench.stand.settings import RunSettings

#: The longest a block may span [s]: a module's blocks leave at least this often, at any rate.
MAX_BLOCK_S = 0.1


def block_size_for(sample_rate_hz: float, block_size: int) -> int:
    """Analyser samples per stand block: ``block_size``, cut to a power of two within :data:`MAX_BLOCK_S`.

    A power of two, as a module's blocks are: scripts count on it (the vendor's
    ``streaming.py`` takes an FFT of the whole blocks it collected, and fails on an odd count).

    Parameters
    ----------
    sample_rate_hz : float
        The analyser's rate [Hz].
    block_size : int
        The block size asked for (``--block-size``) [samples].

    Returns
    -------
    int
        The smaller of ``block_size`` and the largest power of two of at most
        ``MAX_BLOCK_S * sample_rate_hz`` samples (4096 at 65536 Hz, 128 at 2048 Hz: 62.5 ms
        at every analyser rate).
    """
    longest = int(sample_rate_hz * MAX_BLOCK_S)
    return max(1, min(int(block_size), 1 << (max(longest, 1).bit_length() - 1)))


def stand_source(settings: RunSettings, block_size: int, *, until_stopped: bool = False) -> Acquisition | RunningStand:
    """The stand a measurement streams: iterate it for its blocks (a fixed run's ``.run()`` for the record).

    Parameters
    ----------
    settings : RunSettings
        The stand's settings, the setup's sample rate in them.
    block_size : int
        Analyser samples per block (:func:`block_size_for` has cut it already) [samples].
    until_stopped : bool
        The running stand, whose blocks never run out (``settings.duration`` unused); else a
        run of ``settings.duration``.

    Returns
    -------
    Acquisition or RunningStand
    """
    if until_stopped:
        return RunningStand(settings, block_size=block_size)
    return Acquisition(settings, block_size=block_size)
