"""A run file's spectra, FRF and run-up as pandas DataFrames: the notebook's side of ``bench spectrum``/``runup``.

Each function takes a run (:func:`analysis.runfiles.reader.read_run`) or a run file's path, a channel
by name (default: the first displacement channel), and the analyser's settings by keyword
(:func:`analysis.pulse.fft_analyser.analyser_setup`: ``lines``, ``span_hz``, ``window``, ``overlap``,
``averaging``, ``averages``; without ``span_hz`` and ``lines`` both are fitted to the channel's line,
:mod:`analysis.pulse.band`, as ``bench spectrum`` fits them); the frame's columns are those ``bench spectrum --out S.csv`` and
``bench runup -o R.csv`` write, and ``frame.attrs`` holds the set-up (span, lines, resolution,
window, averages) and the channels' names.
"""

from __future__ import annotations

from os import PathLike
from typing import Any

from analysis.runfiles.reader import Channel, Run


def spectrum_frame(source: Run | str | PathLike[str], channel: str | None = None, *, density: bool = False,
                   db_reference: float | None = None, **settings: Any):
    """The averaged autospectrum (or PSD) of one channel as a DataFrame.

    Parameters
    ----------
    source : Run or path
        A run read already, or its file.
        A run, or a run file to read.
    channel : str, optional
        The channel's name; default the first displacement channel.
    density : bool
        PSD [EU^2/Hz] instead of the autospectrum [EU^2 per line].
    db_reference : float, optional
        Add a column in dB re this value [EU] (e.g. 1e-6 m/s^2, ISO 1683's for acceleration).
    **settings
        The analyser's settings.

    Returns
    -------
    pandas.DataFrame
        ``frequency [Hz]``, ``<channel> autospectrum [m^2]`` (or ``psd [m^2/Hz]``), and the dB
        column when asked; ``attrs``: ``channel``, ``units``, ``kind``, ``n_averages``, ``setup``.

    Raises
    ------
    KeyError
        No channel of that name (the message lists them), or no displacement channel.
    ValueError
        A setting out of range for the channel (the analyser's message).
    """
    from analysis.pulse.fft_analyser import autospectrum, psd

    c = _channel(_run(source), channel)
    settings = _fitted(c, settings)
    spectrum = (psd if density else autospectrum)(c.data, c.sample_rate, units=c.units, channel=c.name, **settings)
    frame = spectrum.to_frame(db_reference)
    frame.attrs.update(channel=c.name, units=spectrum.units, kind=spectrum.kind, n_averages=spectrum.n_averages,
                       setup=spectrum.setup.to_dict())
    return frame


def frf_frame(source: Run | str | PathLike[str], output: str, reference: str, **settings: Any):
    """Cross spectra from channel ``reference`` (the input) to ``output``: G_xy, H1, H2 and coherence.

    Parameters
    ----------
    source : Run or path
        A run read already, or its file.
    output, reference : str
        The channels' names; the same sample rate and length.
    **settings
        The analyser's settings (``averaging="peak"`` is refused).

    Returns
    -------
    pandas.DataFrame
        The columns of :meth:`analysis.pulse.fft_analyser.CrossSpectra.to_frame`; ``attrs``:
        ``input``, ``output``, ``frf_units``, ``n_averages``, ``setup``. With one average the
        coherence is 1 at every line whatever the signals: average several records.

    Raises
    ------
    KeyError
        A channel that does not exist.
    ValueError
        The channels differ in rate or length, or a setting is out of range.
    """
    from analysis.pulse.fft_analyser import cross_spectra

    run = _run(source)
    x, y = _channel(run, reference), _channel(run, output)
    if x.sample_rate != y.sample_rate or x.data.size != y.data.size:
        raise ValueError(f"{reference!r} ({x.sample_rate:g} Hz, {x.data.size} samples) and {output!r} "
                         f"({y.sample_rate:g} Hz, {y.data.size} samples) must have one rate and length")
    settings = _fitted(y, settings)  # the output's line, as bench spectrum --channel OUTPUT --reference INPUT
    cross = cross_spectra(x.data, y.data, x.sample_rate, units_x=x.units, units_y=y.units, input=x.name,
                          output=y.name, **settings)
    frame = cross.to_frame()
    frame.attrs.update(input=x.name, output=y.name, frf_units=cross.frf_units, n_averages=cross.n_averages,
                       setup=cross.setup.to_dict())
    return frame


def runup_frame(source: Run | str | PathLike[str], channel: str | None = None, **settings: Any):
    """The run-up from rest: per time slice the dominant frequency, the peak-to-peak and the spin.

    Parameters
    ----------
    source : Run or path
        A run read already, or its file.
    channel : str, optional
        Default the first displacement channel.
    **settings
        :func:`analysis.pulse.runup.spectrogram`'s ``lines``, ``window``, ``overlap``, ``span_hz``.

    Returns
    -------
    pandas.DataFrame
        ``time [s]``, ``dominant frequency [Hz]``, ``peak-to-peak [<units>]`` and, where the run has an
        angular-velocity channel, ``angular velocity [rad/s]`` (its mean over each slice), as
        ``bench runup -o R.csv`` writes them; ``attrs``: ``channel``, ``units``, ``setup``.
    """
    from analysis.pulse.runup import spectrogram

    run = _run(source)
    c = _channel(run, channel)
    gram = spectrogram(c.data, c.sample_rate, units=c.units, channel=c.name, **settings)
    frame = gram.to_frame()
    spins = run.by_measurement("angular_velocity")
    if spins:
        frame["angular velocity [rad/s]"] = gram.slice_means(spins[0].data, spins[0].sample_rate)
    frame.attrs.update(channel=c.name, units=c.units, setup=gram.setup.to_dict())
    return frame


def _fitted(c: Channel, settings: dict[str, Any]) -> dict[str, Any]:
    """``settings`` with span and lines fitted to ``c``'s line when neither is given, as ``bench spectrum`` does.

    (:func:`analysis.pulse.band.fitting_band`; a record without a line keeps the analyser's default.)
    """
    if settings.get("span_hz") is not None or settings.get("lines") is not None:
        return settings
    from analysis.pulse.band import fitting_band

    band = fitting_band(c.data, c.sample_rate)
    return settings if band is None else {**settings, "span_hz": band.span_hz, "lines": band.lines}


def _run(source: Run | str | PathLike[str]) -> Run:
    if isinstance(source, Run):
        return source
    from analysis.runfiles.reader import read_run

    return read_run(source)


def _channel(run: Run, name: str | None) -> Channel:
    if name is None:
        found = run.by_measurement("displacement")
        if not found:
            raise KeyError(f"{run.path}: no displacement channel; name one (channels: {', '.join(run.channels)})")
        return found[0]
    if name not in run.channels:
        raise KeyError(f"{run.path}: no channel {name!r} (channels: {', '.join(run.channels)})")
    return run.channels[name]
