"""Analyse a run file: every channel, then the vibroactuator's own numbers.

SI units throughout; millimetres, rpm and bar appear only in :meth:`RunAnalysis.to_dict`,
the reporting edge, in keys that name their unit.
"""

from __future__ import annotations

import dataclasses
from os import PathLike

import numpy as np

from analysis.base.errors import RunFileError
from analysis.estimators.oscillation import Oscillation, analyze_oscillation
from analysis.estimators.results import ChannelResult, RunAnalysis
from analysis.estimators.rotation import steady_mean
from analysis.estimators.transitions import segments, transitions
from analysis.runfiles.reader import Channel, Run, read_run

#: A displacement record that spans less than this [m] is a seated lid (seat compression,
#: target runout and noise are micrometres; a lid that lifts moves tenths of millimetres).
SEATED_SPAN_M = 50e-6
#: Below this mean rate a lid without oscillation counts as not turning [rad/s] (0.1 rpm).
STILL_RAD_S = 0.01
#: A sample beyond this magnitude [SI units] is no instrument's reading but a damaged value: it
#: is refused. Below it nothing the estimators compute overflows (a record's FFT power is at most
#: (N max|x|)^2, 1e248 for 2^40 samples); above it one sample turns every spectral line to inf/inf.
WILD_SAMPLE_SI = 1e100


def analyze(source: Run | str | PathLike[str], *, channel: str | None = None,
            max_duration: float | None = None) -> RunAnalysis:
    """Analyse a run: a run file's path, or a :class:`analysis.runfiles.reader.Run` already in memory.

    The one entry point of the Python API: :func:`analyze_file` for a path,
    :func:`analyze_run` for a run (from :func:`analysis.read_run` or ``bench.to_analysis``);
    both give the numbers ``bench analyze`` prints.

    Parameters
    ----------
    source : analysis.runfiles.reader.Run, str or path-like
        What to analyse.
    channel : str, optional
        Name of the displacement channel to use when there are several; default the first.
    max_duration : float, optional
        Analyse only each channel's last ``max_duration`` seconds [s] (see :func:`analyze_file`).

    Raises
    ------
    RunFileError
        The file breaks the contract, or ``channel`` is not one of its displacement channels.
    """
    if isinstance(source, Run):
        return analyze_run(source, channel=channel, max_duration=max_duration)
    return analyze_file(source, channel=channel, max_duration=max_duration)


def analyze_file(path: str | PathLike[str], *, channel: str | None = None,
                 max_duration: float | None = None) -> RunAnalysis:
    """Read and analyse a run file.

    Parameters
    ----------
    path : str or path-like
        Run file.
    channel : str, optional
        Name of the displacement channel to use when there are several; default the first.
    max_duration : float, optional
        The record length the analysis needs [s]: only each channel's last ``max_duration``
        seconds are read (chunk by chunk, and only they count against the reading budget)
        and analysed; the steady state the pipeline reports is at a record's end. The result
        says when a record was cut (``record_cut``, per channel ``samples_read``). Default:
        the whole record.

    Raises
    ------
    RunFileError
        The file breaks the contract, or ``channel`` is not one of its displacement channels.
    """
    return analyze_run(read_run(path, max_duration=max_duration), channel=channel, max_duration=max_duration)


def analyze_run(run: Run, *, channel: str | None = None, max_duration: float | None = None) -> RunAnalysis:
    """Analyse a run already read by :func:`analysis.runfiles.reader.read_run` (see :func:`analyze_file`).

    Raises
    ------
    RunFileError
        ``channel`` is not one of the run's displacement channels, or a channel holds a sample
        beyond :data:`WILD_SAMPLE_SI` (a damaged value).
    """
    if max_duration is not None:  # a run read whole, cut as read_run(max_duration=...) would read it
        run = dataclasses.replace(run, channels={n: c.last(max_duration) for n, c in run.channels.items()})
    check_samples(run)
    # an estimate that is undefined (a flat record's 0/0) comes out NaN and is reported as such
    # (None, '-'): numpy's warnings about it would only be noise on the terminal
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        result = _analyze(run, channel, max_duration)
        if run.schedule is None:
            return result
        # settings changed during the run: its holds and where the oscillation started and stopped
        disp = _displacement(run, channel)
        found = () if disp is None else tuple(transitions(run, disp, run.schedule))
        held = tuple(segments(run, run.schedule))
    return dataclasses.replace(result, schedule=run.schedule, segments=held, transitions=found)


def check_samples(run: Run) -> None:
    """Refuse a run with a channel holding a sample beyond :data:`WILD_SAMPLE_SI` (a damaged value).

    Two passes over each channel (its maximum and minimum), no copy. Every command that
    computes from a run's samples checks them first (:func:`bench.cli.reading.load`).

    Raises
    ------
    RunFileError
        Naming the channel, the sample and its value.
    """
    for c in run.channels.values():
        if c.data.size and max(float(c.data.max()), -float(c.data.min())) > WILD_SAMPLE_SI:
            _refuse_wild(run, c)


def _refuse_wild(run: Run, c: Channel) -> None:
    i = int(np.flatnonzero(~(np.abs(c.data) <= WILD_SAMPLE_SI))[0])
    raise RunFileError(run.path, f"entry/channels/{c.name}",
                       f"sample {i + c.skipped} is {c.data[i]:.3g} {c.units}, beyond any instrument's reading "
                       f"(|x| > {WILD_SAMPLE_SI:g} {c.units}): a damaged value")


def _analyze(run: Run, channel: str | None, max_duration: float | None) -> RunAnalysis:
    disp = _displacement(run, channel)
    oscillations = {name: _oscillation(c) for name, c in run.channels.items()}
    channels = {name: _summary(c, oscillations[name]) for name, c in run.channels.items()}
    # built up by dataclasses.replace, so every field is named as the class declares it (typed)
    result = RunAnalysis(file=run.path, mode=run.mode, channels=channels, max_duration_s=max_duration)
    lower_bounds: set[str] = set()
    still = False
    osc = oscillations[disp.name] if disp is not None else None
    if disp is not None and osc is not None:
        if osc.oscillation != "none" and float(np.ptp(disp.data)) < SEATED_SPAN_M:
            # the lid never moved more than seat compression, runout and noise: no oscillation
            osc = dataclasses.replace(osc, oscillation="none")
            oscillations[disp.name] = osc
            channels[disp.name] = _summary(disp, osc)
        still = osc.oscillation == "none"
        result = dataclasses.replace(
            result,
            channels=channels,
            displacement_channel=disp.name,
            oscillation=osc.oscillation,
            # no oscillation has no frequency: the strongest noise bin is not one
            frequency_hz=None if still else osc.frequency_hz,
            peak_to_peak_m=osc.peak_to_peak,
            amplitude_m=osc.amplitude,
            steady_start_s=disp.start_offset + osc.window_start_s,
            fft=osc.fft,
            frequency_sigma_hz=osc.frequency_sigma_hz,
            peak_to_peak_sigma_m=osc.peak_to_peak_sigma,
        )
        if disp.overload:  # a clipped or compressed reading: the swing was at least this
            lower_bounds |= {"amplitude", "peak_to_peak"}
    pressure = _supply_pressure(run)
    if pressure is not None:
        result = dataclasses.replace(result, supply_pressure_pa=float(pressure.data.mean()))
        if pressure.overload:  # readings past the range, held at the display limit: at least this
            lower_bounds.add("supply_pressure")
    spins = run.by_measurement("angular_velocity")
    if spins:
        spin, _ = steady_mean(spins[0].data, spins[0].sample_rate)
        # a seated lid that does not turn has no angular velocity (not "-0.0 rpm"); a seated
        # lid the jets turn keeps its rate
        if not (still and abs(spin.mean) < STILL_RAD_S):
            result = dataclasses.replace(result, angular_velocity_rad_s=spin.mean + 0.0, angular_velocity_settled=spin.settled,
                          angular_velocity_status=spin.status,
                          angular_velocity_sigma_rad_s=_spin_sigma(spin.sigma, spin.mean, spins[0]),
                          angular_velocity_calibration_stated=spins[0].calibration_uncertainty is not None)
            if spins[0].overload:  # the converter at its output limit reads less than the lid turns
                lower_bounds.add("angular_velocity")
    return dataclasses.replace(result, lower_bounds=frozenset(lower_bounds))


def _spin_sigma(scatter: float, mean: float, channel: Channel) -> float:
    """The steady spin's 1-sigma [rad/s]: the record's scatter and the tachometer's stated calibration.

    The calibration (``@calibration_uncertainty``, relative) is the larger share on a steady
    record: a gain error moves every sample alike, so no scatter shows it.
    """
    u = channel.calibration_uncertainty
    return scatter if u is None else float(np.hypot(scatter, u * mean))


def _displacement(run: Run, name: str | None) -> Channel | None:
    if name is None:
        found = run.by_measurement("displacement")
        return found[0] if found else None
    if name not in run.channels:
        raise RunFileError(run.path, f"entry/channels/{name}", "no such channel (--channel)")
    chosen = run.channels[name]
    if chosen.measurement != "displacement":
        raise RunFileError(
            run.path, f"entry/channels/{name}",
            f"measurement is {chosen.measurement!r}, not displacement (--channel)",
        )
    return chosen


def _supply_pressure(run: Run) -> Channel | None:
    """The manometer: the channel called supply_pressure if several measure pressure."""
    found = run.by_measurement("pressure")
    named = [c for c in found if c.name == "supply_pressure"]
    candidates = named or found
    return candidates[0] if candidates else None


def _oscillation(c: Channel) -> Oscillation | None:
    return analyze_oscillation(c.data, c.sample_rate)


def _summary(c: Channel, osc: Oscillation | None) -> ChannelResult:
    return ChannelResult(
        measurement=c.measurement,
        units=c.units,
        sample_rate_hz=c.sample_rate,
        mean=float(c.data.mean()),
        dominant_frequency_hz=None if osc is None or osc.oscillation == "none" else osc.record_frequency_hz,
        amplitude=None if osc is None else osc.amplitude,
        oscillation=None if osc is None else osc.oscillation,
        overload=c.overload,
        overload_count=c.overload_count,
        samples_read=int(c.data.size),
        samples_recorded=c.samples_recorded,
    )
