"""CSV: ``time [s]`` then one ``name [unit]`` column per channel, the layout the CSV importer reads.

A CSV table has one abscissa, so it holds the channels of one sample rate: those at the
fastest rate are written and the others named in a note (UFF58 and MAT keep them all).
Numbers are written with 17 significant digits (a float64 read back is the same float).
Spectra: ``frequency [Hz]`` then, per autospectrum, ``name autospectrum [EU^2]`` and, per
cross spectrum, H1 magnitude and phase and the coherence.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis.pulse.fft_analyser import CrossSpectra, Spectrum
from analysis.runfiles.reader import Channel, Run

#: Rows pandas formats in one call [-]: a signal is heeded between calls, so a Ctrl-C waits at most
#: one chunk (~0.1 s; one call for a 2 s run's 131 072 rows held SIGINT for 10 s under load).
CHUNK_ROWS = 8192


def write_time(path: Path, run: Run, channels: list[Channel]) -> list[str]:
    """The fastest channels (and their common start offset) as one table."""
    rate = max(c.sample_rate for c in channels)
    chosen = [c for c in channels if c.sample_rate == rate]
    n = min(c.data.size for c in chosen)
    notes = [f"csv holds one sample rate: left out {c.name} ({c.sample_rate:g} Hz); "
             f"use --to uff58 or mat to keep it" for c in channels if c.sample_rate != rate]
    offsets = {c.start_offset for c in chosen}
    if len(offsets) > 1:
        raise ValueError(f"channels at {rate:g} Hz start at different offsets {sorted(offsets)}: "
                         "a CSV has one time column")
    columns = {"time [s]": offsets.pop() + np.arange(n) / rate}
    columns.update({f"{c.name} [{c.units}]": c.data[:n] for c in chosen})
    pd.DataFrame(columns).to_csv(path, index=False, float_format="%.17g", chunksize=CHUNK_ROWS)
    return notes


def write_spectra(path: Path, run: Run, spectra: list) -> list[str]:
    """Every spectrum on one frequency axis (they must share their set-up's lines and span)."""
    axes = {(s.frequency_hz.size, s.setup.resolution_hz) for s in spectra}
    if len(axes) > 1:
        raise ValueError("spectra with different lines or spans cannot share one CSV")
    columns = {"frequency [Hz]": spectra[0].frequency_hz}
    for s in spectra:
        if isinstance(s, Spectrum):
            columns[f"{s.channel} {s.kind} [{s.units}]"] = s.values
        elif isinstance(s, CrossSpectra):
            name = f"{s.output}/{s.input}"
            columns[f"H1 {name} magnitude [{s.frf_units}]"] = np.abs(s.h1)
            columns[f"H1 {name} phase [deg]"] = np.degrees(np.angle(s.h1))
            columns[f"coherence {name} [1]"] = s.coherence
    pd.DataFrame(columns).to_csv(path, index=False, float_format="%.17g", chunksize=CHUNK_ROWS)
    return []
