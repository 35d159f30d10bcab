"""``bench spectrum``: PULSE-style averaged autospectra, PSD, FRF and coherence of a run file.

Registered in the ``bench`` group's command table as ``"spectrum":
"bench.cli.spectrum:spectrum"``. The options and :func:`compute_spectra` are shared by
``bench export --spectra`` and ``bench plot``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import click

from bench.cli.options import FiniteFloatRange, UserError
from bench.cli.reading import LINE_CHOICES, WINDOW_CHOICES, load, pick, target, writing

if TYPE_CHECKING:  # numpy and scipy behind these: imported when the command runs, not for --help
    import numpy as np

    from analysis.pulse.fft_analyser import CrossSpectra, Spectrum
    from analysis.pulse.trigger import Trigger
    from analysis.runfiles.reader import Channel, Run

SLOPES = ("rising", "falling")  # analysis.pulse.trigger.SLOPES, tested equal
OUT_SUFFIXES = (".csv", ".uff", ".unv", ".png")


def spectrum_options(command: Callable) -> Callable:
    """The FFT set-up options, in PULSE's words."""
    options = [
        click.option("--channel", "channels", multiple=True, metavar="NAME",
                     help="Channel to analyse (repeat for several)  [default: every channel the set-up fits]"),
        click.option("--lines", type=click.Choice(LINE_CHOICES), default=None,
                     help="FFT lines of the baseband (record = 2.56 x lines samples)  [default: without --span, "
                          "chosen from the record's line (df <= f0/40); with it, 6400 or the most that fit]"),
        click.option("--span", "span_hz", type=FiniteFloatRange(), default=None,
                     help="Frequency span [Hz], up to fs/2.56: fs/2.56/2^k is a decimated baseband, any other "
                          "is shown from the binary span above it  [default: without --lines, the smallest binary "
                          "span holding 10 x the record's line; fs/2.56 with --lines or without a line]"),
        click.option("--window", type=click.Choice(WINDOW_CHOICES), default="hann", show_default=True,
                     help="Time window (amplitude and noise-bandwidth corrected)."),
        click.option("--overlap", "overlap_pct", type=FiniteFloatRange(0.0, 75.0), default=50.0, show_default=True,
                     help="Record overlap [%]."),
        click.option("--averages", default="all", show_default=True, metavar="N|exp:N|peak|all",
                     help="Linear over N records (all: every record that fits), exponential with "
                          "time constant N records, or peak hold."),
        click.option("--reference", metavar="CH", default=None,
                     help="Input channel: also cross spectrum, FRF H1/H2 and coherence from CH to each channel."),
        click.option("--trigger", "trigger_spec", metavar="CH:LEVEL[:rising|falling]", default=None,
                     help="Level trigger on channel CH at LEVEL [the channel's SI unit]: records start at triggers."),
        click.option("--pretrigger", default="0", show_default=True, metavar="SAMPLES|P%",
                     help="Samples recorded before each trigger, or a percentage of the record."),
        click.option("--hysteresis", type=FiniteFloatRange(min=0.0), default=0.0, show_default=True,
                     help="Trigger re-arming band [the trigger channel's SI unit]."),
        click.option("--trigger-average", type=click.Choice(["frequency", "time"]), default="frequency",
                     show_default=True, help="Average triggered records' spectra, or the records themselves."),
    ]
    for option in reversed(options):
        command = option(command)
    return command


def parse_averages(text: str) -> tuple[str, int | None]:
    """``"all"``, ``"N"``, ``"exp:N"`` or ``"peak"`` -> (averaging, N)."""
    word = text.strip().lower()
    try:
        if word == "all":
            return "linear", None
        if word in ("peak", "peak-hold", "max"):
            return "peak", None
        if word.startswith(("exp:", "exponential:")):
            n = int(word.split(":", 1)[1])
            kind = "exponential"
        else:
            n = int(word)
            kind = "linear"
    except ValueError:
        raise UserError(f"--averages {text!r}: give N, exp:N, peak or all") from None
    if n < 1:
        raise UserError(f"--averages {text!r}: N must be >= 1")
    return kind, n


def parse_trigger(spec: str | None, pretrigger: str, hysteresis: float) -> tuple[str, Trigger] | None:
    """``CH:LEVEL[:slope]`` and ``--pretrigger`` -> (channel, Trigger)."""
    from analysis.pulse.trigger import Trigger

    if spec is None:
        return None
    parts = spec.split(":")
    slope = "rising"
    if parts[-1].lower() in SLOPES:
        slope = parts.pop().lower()
    try:
        level = float(parts.pop())
        if not parts or not math.isfinite(level):
            raise ValueError
    except (ValueError, IndexError):
        raise UserError(f"--trigger {spec!r}: give CH:LEVEL or CH:LEVEL:rising|falling") from None
    text = pretrigger.strip()
    try:
        if text.endswith("%"):
            trig = Trigger(level=level, slope=slope, pretrigger_percent=float(text[:-1]), hysteresis=hysteresis)
        else:
            trig = Trigger(level=level, slope=slope, pretrigger_samples=int(text), hysteresis=hysteresis)
    except ValueError as exc:
        raise UserError(f"--pretrigger {pretrigger!r}: {exc}") from None
    return ":".join(parts), trig


def settings_from(lines: str | None, span_hz: float | None, window: str, overlap_pct: float,
                  averages: str) -> dict:
    """The keyword settings of :func:`analysis.pulse.fft_analyser.analyser_setup`."""
    averaging, n = parse_averages(averages)
    return dict(lines=None if lines is None else int(lines), span_hz=span_hz, window=window,
                overlap=overlap_pct / 100.0, averaging=averaging, averages=n)


def compute_spectra(run: Run, names: tuple[str, ...], settings: dict, *, density: bool = False,
                    reference: str | None = None, trigger: tuple[str, Trigger] | None = None,
                    trigger_average: str = "frequency") -> tuple[list[Spectrum | CrossSpectra], list[str]]:
    """Autospectra (or PSDs) of the channels, and cross spectra from ``reference`` to each.

    Parameters
    ----------
    run : Run
        As read by :func:`analysis.runfiles.reader.read_run`.
    names : tuple of str
        Channels to analyse; empty: every channel the set-up fits.
    settings : dict
        :func:`analysis.pulse.fft_analyser.analyser_setup` keywords (:func:`settings_from`).
    density : bool
        PSD [EU^2/Hz] instead of autospectra [EU^2].
    reference : str, optional
        Input channel of the cross spectra.
    trigger : (str, Trigger), optional
        Trigger channel and trigger; records then start at its triggers.
    trigger_average : {"frequency", "time"}
        Average the triggered records' spectra, or the records.

    Returns
    -------
    spectra : list
    notes : list of str
        Channels left out by default because the set-up does not fit them.

    Raises
    ------
    UserError
        A channel that does not exist, a setting out of range for a channel, a reference or
        trigger channel at another sample rate: the message names file, channel and limit.
    """
    from analysis.pulse.fft_analyser import analyser_setup, autospectrum, cross_spectra, psd

    notes: list[str] = []
    if settings.get("span_hz") is None and settings.get("lines") is None and trigger is None:
        settings, chosen_note = _fitting(run, names, settings)
        notes += chosen_note
    ref = pick(run, [reference])[0] if reference else None
    trig_channel = pick(run, [trigger[0]])[0] if trigger else None
    if names:
        chosen = pick(run, names)
    else:
        chosen = []
        for c in run.channels.values():
            try:
                analyser_setup(c.sample_rate, c.data.size, **settings)
            except ValueError as exc:
                notes.append(f"note: {run.path}: channel {c.name!r} left out: {exc}")
                continue
            chosen.append(c)
        if not chosen:
            raise UserError(f"{run.path}: no channel fits the set-up ({notes[0].split(': ', 3)[-1]})")
    for other, role in ((ref, "reference"), (trig_channel, "trigger")):
        if other is None:
            continue
        for c in chosen:
            if c.sample_rate != other.sample_rate or c.data.size != other.data.size:
                raise UserError(f"{run.path}: {role} channel {other.name!r} ({other.sample_rate:g} Hz, "
                               f"{other.data.size} samples) does not match channel {c.name!r} "
                               f"({c.sample_rate:g} Hz, {c.data.size} samples)")
    spectra: list[Spectrum | CrossSpectra] = []
    function = psd if density else autospectrum
    for c in chosen:
        try:
            records = _records(c, trig_channel, trigger, settings, trigger_average)
            spectra.append(function(c.data, c.sample_rate, units=c.units, channel=c.name,
                                    records=records, **_without_lines(settings, records)))
            if ref is not None and ref.name != c.name:
                pair = None
                if records is not None:
                    ref_records = _records(ref, trig_channel, trigger, settings, trigger_average)
                    assert ref_records is not None  # a trigger gave records for c: it gives them for ref
                    pair = (ref_records, records)
                spectra.append(cross_spectra(ref.data, c.data, c.sample_rate, units_x=ref.units,
                                             units_y=c.units, input=ref.name, output=c.name,
                                             records=pair, **_without_lines(settings, records)))
        except ValueError as exc:
            raise UserError(f"{run.path}: channel {c.name!r}: {exc}") from None
    notes += _coherence_notes(run, spectra)
    return spectra, notes


def _fitting(run: Run, names: tuple[str, ...], settings: dict) -> tuple[dict, list[str]]:
    """Span and lines chosen from the record's dominant line (:func:`analysis.pulse.band.fitting_band`).

    The line is the displacement's when there is one (else the first channel's asked for, else
    the first channel's); a record without a line keeps the analyser's default (fs / 2.56).
    """
    from analysis.base.text import with_sigma
    from analysis.pulse.band import fitting_band

    candidates = pick(run, names) if names else list(run.channels.values())
    shown = next((c for c in candidates if c.measurement == "displacement"), candidates[0] if candidates else None)
    if shown is None:
        return settings, []
    band = fitting_band(shown.data, shown.sample_rate)
    if band is None:
        return settings, []
    note = (f"note: {run.path}: span {band.span_hz:g} Hz and {band.lines} lines chosen for the "
            f"{with_sigma(band.line_hz, None, 2)} Hz line of channel {shown.name!r} (--span, --lines to choose)")
    return {**settings, "span_hz": band.span_hz, "lines": band.lines}, [note]


def _coherence_notes(run: Run, spectra: list) -> list[str]:
    """One note when an FRF's coherence comes from too few averages to mean anything."""
    from analysis.base.text import counted
    from analysis.pulse.fft_analyser import MIN_COHERENCE_AVERAGES, CrossSpectra

    few = [s.n_averages for s in spectra if isinstance(s, CrossSpectra) and s.n_averages < MIN_COHERENCE_AVERAGES]
    if not few:
        return []
    return [f"note: {run.path}: FRF from {counted(min(few), 'average')}: coherence is meaningless below "
            f"{MIN_COHERENCE_AVERAGES} averages (from one it is identically 1); use more (fewer --lines, "
            f"--averages N, a longer run)"]


def _without_lines(settings: dict, records) -> dict:
    if records is None:
        return settings
    return {k: v for k, v in settings.items() if k != "span_hz"}


def _records(c: Channel, trig_channel: Channel | None, trigger, settings: dict,
             trigger_average: str) -> np.ndarray | None:
    """Triggered records of channel ``c`` (time-averaged into one when asked), or None."""
    from analysis.pulse.fft_analyser import analyser_setup
    from analysis.pulse.trigger import triggered_records

    if trigger is None or trig_channel is None:
        return None
    if settings.get("span_hz") not in (None, c.sample_rate / 2.56):
        raise ValueError("a span below fs/2.56 is not available with a trigger")
    setup = analyser_setup(c.sample_rate, c.data.size, **settings)
    n = setup.averages if setup.averaging == "linear" else None
    cut = triggered_records(c.data, c.sample_rate, trigger[1], setup.n_fft, n_records=n,
                            trigger_signal=trig_channel.data)
    return cut.time_average()[None, :] if trigger_average == "time" else cut.records


def summary(spectra: list[Spectrum | CrossSpectra], measurements: dict[str, str], db: bool,
            lines_hz: dict[str, tuple[float, float]] | None = None) -> list[str]:
    """One line for the set-up and one per spectrum: its largest line (above 1 Hz).

    ``lines_hz`` (channel -> frequency and 1-sigma [Hz], as ``bench analyze`` finds the line) places
    the largest line between the spectrum's lines where it is the same line (within two lines):
    the text then says analyze's frequency, to the digits its 1-sigma supports.
    """
    import numpy as np

    from analysis.base.text import with_sigma
    from analysis.pulse.fft_analyser import Spectrum, averaging_text, db_reference

    if not spectra:
        return []
    s0 = spectra[0]
    st = s0.setup
    span = f"span {st.span_hz:g} Hz"
    if st.shown_span_hz is not None:  # between two binary spans: the baseband above it, shown to the span
        span += f" (baseband {st.baseband_span_hz:g} Hz, {st.decimation}x decimation, {st.lines} lines)"
    elif st.decimation > 1:
        span += f" ({st.decimation}x decimation)"
    lines = [f"{st.window_info().pulse_name}, {st.shown_lines} lines, {span}, "
             f"df {st.resolution_hz:g} Hz, {averaging_text(st, s0.n_averages)}, "
             f"{100 * st.overlap:g} % overlap"]
    for s in spectra:
        f = s.frequency_hz
        band = f >= max(1.0, 2 * s.setup.resolution_hz)
        if isinstance(s, Spectrum):
            k = int(np.flatnonzero(band)[np.argmax(s.values[band])])
            value = f"{math.sqrt(s.values[k]):.4g} {s.signal_units} rms" if s.kind == "autospectrum" \
                else f"{s.values[k]:.4g} {s.units}"
            if db:
                ref = db_reference(measurements.get(s.channel, ""))
                per = "" if s.kind == "autospectrum" else " per Hz"  # a PSD's dB are re ref^2/Hz
                value += f" ({float(s.db(ref)[k]):.1f} dB re {ref:g} {s.signal_units}{per})"
            at = f"{f[k]:.3f} Hz"
            found = (lines_hz or {}).get(s.channel)
            if found is not None and abs(found[0] - f[k]) <= 2.0 * s.setup.resolution_hz:
                at = f"{with_sigma(found[0], found[1], 3, compact=True)} Hz (interpolated, as bench analyze)"
            lines.append(f"{s.channel}: {s.kind}, largest line {at}: {value}")
        else:
            k = int(np.flatnonzero(band)[np.argmax(s.gyy[band])])
            h1 = s.h1[k]
            lines.append(f"{s.output}/{s.input}: at {f[k]:.3f} Hz |H1| {abs(h1):.4g} {s.frf_units}, "
                         f"phase {math.degrees(np.angle(h1)):.1f} deg, coherence {s.coherence[k]:.3f}")
    return lines


def analysed_lines(run: Run, spectra: list) -> dict[str, tuple[float, float]]:
    """Each autospectrum's channel's line as ``bench analyze`` finds it: frequency and 1-sigma [Hz].

    The file's analysed frequency (its steady window) for the displacement channel analyze uses,
    the channel's own oscillation for the others; channels without an oscillation are left out.
    """
    from analysis.estimators.oscillation import analyze_oscillation
    from analysis.pulse.fft_analyser import Spectrum

    found: dict[str, tuple[float, float]] = {}
    for s in spectra:
        if not isinstance(s, Spectrum) or s.channel not in run.channels or s.channel in found:
            continue
        c = run.channels[s.channel]
        osc = analyze_oscillation(c.data, c.sample_rate)
        if osc is not None and osc.oscillation != "none":
            found[s.channel] = (osc.frequency_hz, osc.frequency_sigma_hz)
    return found


@click.command("spectrum")
@click.argument("file", type=click.Path(path_type=Path, dir_okay=False))
@spectrum_options
@click.option("--psd", "density", is_flag=True, help="Power spectral density [EU^2/Hz] instead of the autospectrum [EU^2].")
@click.option("--db", is_flag=True, help="Also in dB re the ISO 1683 reference of each measurement (1e-12 m, ...).")
@click.option("--out", type=click.Path(path_type=Path, dir_okay=False), default=None,
              help="Write the spectra: .csv table, .uff (UFF58), or .png figure.")
@click.option("--force", is_flag=True, help="Replace an existing --out file.")
def spectrum(file: Path, channels: tuple[str, ...], lines: str | None, span_hz: float | None, window: str,
             overlap_pct: float, averages: str, reference: str | None, trigger_spec: str | None,
             pretrigger: str, hysteresis: float, trigger_average: str, density: bool, db: bool,
             out: Path | None, force: bool) -> None:
    """Averaged autospectrum or PSD of a run file's channels; FRF and coherence with --reference.

    The set-up is an FFT analyser's: span, lines 100 ... 51200, window, overlap, linear,
    exponential or peak-hold averaging; optionally records started by a level trigger. Span
    and lines default to the record's dominant line (a note says what was chosen). Prints the
    set-up and each channel's largest line (placed as bench analyze places it); --out writes
    the spectra.
    """
    if out is not None:
        target("--out", out, OUT_SUFFIXES, force)
    settings = settings_from(lines, span_hz, window, overlap_pct, averages)
    trigger = parse_trigger(trigger_spec, pretrigger, hysteresis)
    run = load(file)
    spectra, notes = compute_spectra(run, channels, settings, density=density, reference=reference,
                                     trigger=trigger, trigger_average=trigger_average)
    for note in notes:
        click.echo(note, err=True)
    measurements = {name: c.measurement for name, c in run.channels.items()}
    if out is not None:
        write_spectra_out(run, spectra, out, measurements, db=db, force=force)
    for line in summary(spectra, measurements, db, analysed_lines(run, spectra)):
        click.echo(line)
    if out is not None:
        click.echo(f"-> {out}")


def write_spectra_out(run: Run, spectra: list, out: Path, measurements: dict[str, str], *, db: bool,
                      force: bool = False) -> None:
    """Write spectra to ``out`` by its suffix (atomically; an existing file only with ``force``).

    Raises
    ------
    UserError
        Nothing to write, or ``out`` appeared meanwhile (without ``force``) or cannot be written.
    FailedFile
        The disk is full (or another write failure); nothing was written.
    """
    from analysis.base.atomic import atomic_target

    suffix = out.suffix.lower()
    with writing("--out", out):
        if suffix == ".png":
            from analysis.plots import plot_spectra

            with atomic_target(out, replace=force) as tmp:
                plot_spectra(spectra, tmp, measurements=measurements, db=db, title=Path(run.path).name)
            return
        from analysis.exchange.exporters import export_run

        try:
            export_run(run, out, "csv" if suffix == ".csv" else "uff58", spectra=spectra, force=force)
        except ValueError as exc:
            raise UserError(f"--out {out}: {exc}") from None
