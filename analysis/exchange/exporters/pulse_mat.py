"""The PULSE MATLAB export layout, via scipy.io.savemat (MATLAB 5 format).

``File_Header`` (``Date``, ``Time``, ``NumberOfChannels``, ``Title``) and, per channel N
from 1, ``Channel_N_Header`` and ``Channel_N_Data``. Header values are strings, as PULSE
writes them: ``SignalName``, ``Unit``, ``SampleFrequency`` and ``Delta`` (time records) or
``Delta`` in Hz with ``XUnit = "Hz"`` and ``Domain = "Frequency"`` (spectra, which the
importer refuses as time data). Units are SI, except pressure, written in bar: PULSE's
acoustic habit reads a bare Pa as a microphone (:mod:`analysis.exchange.importers.pulse_mat`).
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import scipy.io

from analysis.base.units import PA_PER_BAR
from analysis.pulse.fft_analyser import CrossSpectra, Spectrum
from analysis.runfiles.reader import Channel, Run


def write_time(path: Path, run: Run, channels: list[Channel]) -> list[str]:
    """Every channel as ``Channel_N_Header`` / ``Channel_N_Data``."""
    variables: dict[str, object] = {"File_Header": _file_header(run, len(channels))}
    for i, c in enumerate(channels, start=1):
        unit, scale = ("bar", 1.0 / PA_PER_BAR) if c.measurement == "pressure" else (c.units, 1.0)
        variables[f"Channel_{i}_Header"] = {
            "SignalName": c.name, "Unit": unit, "Measurement": c.measurement,
            "SampleFrequency": repr(float(c.sample_rate)), "Delta": repr(1.0 / c.sample_rate),
            "XUnit": "s", "Domain": "Time", "NumberOfSamples": str(c.data.size),
            "StartOffset": repr(float(c.start_offset)),
        }
        variables[f"Channel_{i}_Data"] = np.asarray(c.data, dtype=np.float64) * scale
    _save(path, variables)
    return []


def write_spectra(path: Path, run: Run, spectra: list) -> list[str]:
    """Autospectra, and for cross spectra the FRF H1 (complex) and the coherence."""
    items: list[tuple[dict, np.ndarray]] = []
    for s in spectra:
        setup = s.setup
        common = {"XUnit": "Hz", "Domain": "Frequency", "Delta": repr(setup.resolution_hz),
                  "Window": setup.window_info().pulse_name, "Lines": str(setup.shown_lines),
                  "Span": repr(setup.span_hz), "Averages": str(s.n_averages),
                  "Averaging": setup.averaging, "NumberOfSamples": str(s.frequency_hz.size)}
        if isinstance(s, Spectrum):
            items.append(({"SignalName": f"Autospectrum({s.channel})", "Unit": s.units,
                           "FunctionType": "Autospectrum", **common}, s.values))
        elif isinstance(s, CrossSpectra):
            items.append(({"SignalName": f"FRF({s.output}/{s.input}) H1", "Unit": s.frf_units,
                           "FunctionType": "Frequency Response H1", **common}, s.h1))
            items.append(({"SignalName": f"Coherence({s.output}/{s.input})", "Unit": "",
                           "FunctionType": "Coherence", **common}, np.nan_to_num(s.coherence)))
    variables: dict[str, object] = {"File_Header": _file_header(run, len(items))}
    for i, (header, data) in enumerate(items, start=1):
        variables[f"Channel_{i}_Header"] = header
        variables[f"Channel_{i}_Data"] = np.asarray(data)
    _save(path, variables)
    return []


def _file_header(run: Run, n: int) -> dict:
    try:
        when = datetime.fromisoformat(run.start_time.replace("Z", "+00:00")).astimezone(UTC)
        date, time = when.strftime("%d-%b-%Y"), when.strftime("%H:%M:%S")
    except ValueError:
        date, time = "", ""
    return {"Date": date, "Time": time, "NumberOfChannels": str(n),
            "Title": f"vibrobench {run.mode} run {Path(run.path).name}"}


def _save(path: Path, variables: dict) -> None:
    with open(path, "wb") as fh:  # a file object: savemat would append .mat to the temporary
        scipy.io.savemat(fh, variables, format="5", do_compression=True, oned_as="column")
