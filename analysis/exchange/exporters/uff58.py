"""Universal File Format dataset 58 via pyuff: time records and spectra, ASCII or binary.

What a PULSE or ME'scope user looks for in each dataset:

- ``id1`` the channel (for spectra ``Autospectrum(z)``, ``FRF(z/supply_pressure) H1``,
  ``Coherence(...)``), ``id2`` the measurement and unit, ``id3`` the run's start time
  (``17-Dec-26 17:22:16``, UTC), ``id4`` the source file and its mode, ``id5`` the set-up
  (sample rate, or window, lines, span, averages);
- function type 1 time response, 2 auto spectrum (rms^2 per line), 9 power spectral
  density, 4 frequency response function (complex, H1), 6 coherence. (UFF's type 12 is a
  linear "spectrum", not an autospectrum, and pyuff does not write it);
- response node = the channel's position in the file (1, 2, ...), direction +Z (3) for
  displacement, velocity and acceleration (the lid moves vertically), 0 for scalars; the
  reference node/direction of an FRF is its input channel's;
- abscissa seconds (type 17) or hertz (type 18), ordinate data type by measurement
  (8 displacement, 11 velocity, 12 acceleration, 15 pressure, 21 sound pressure,
  9 force, 19 angular velocity), axis labels and units in SI.
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pyuff

from analysis.exchange.importers.uff import SPEC_DATA_TYPES
from analysis.pulse.fft_analyser import CrossSpectra, Spectrum, averaging_text
from analysis.runfiles.reader import Channel, Run

_DATA_TYPE = {m: t for t, m in sorted(SPEC_DATA_TYPES.items(), reverse=True)}
_MOTION = ("displacement", "velocity", "acceleration")
#: SI unit -> (length, force) exponents of UFF's unit system.
_EXPONENTS = {"m": (1, 0), "m/s": (1, 0), "m/s2": (1, 0), "N": (0, 1), "Pa": (-2, 1)}
TIME, AUTOSPECTRUM, FRF, COHERENCE, PSD = 1, 2, 4, 6, 9
REAL_DOUBLE, COMPLEX_DOUBLE = 4, 6
SECONDS, HERTZ = 17, 18


def write_time(path: Path, run: Run, channels: list[Channel], *, binary: bool = False) -> list[str]:
    """One function-type-1 dataset 58 per channel, ordinate in SI."""
    nodes = _nodes(run)
    sets = []
    for c in channels:
        sets.append(_dataset(
            binary=binary, id1=c.name, id2=f"{c.measurement} [{c.units}]", id3=_when(run),
            id4=f"vibrobench {run.mode} run {Path(run.path).name}",
            id5=f"time record, fs {c.sample_rate:g} Hz",
            func_type=TIME, node=nodes[c.name], measurement=c.measurement, units=c.units,
            abscissa=(SECONDS, "Time", "s", c.start_offset, 1.0 / c.sample_rate),
            data=np.asarray(c.data, dtype=np.float64)))
    _write(path, sets)
    return []


def write_time_binary(path: Path, run: Run, channels: list[Channel]) -> list[str]:
    """:func:`write_time` in UFF's binary form."""
    return write_time(path, run, channels, binary=True)


def write_spectra(path: Path, run: Run, spectra: list, *, binary: bool = False) -> list[str]:
    """Autospectra as function type 2 (PSDs 9); cross spectra as an FRF H1 (4) and a coherence (6)."""
    nodes = _nodes(run)
    sets = []
    for s in spectra:
        setup = s.setup
        abscissa = (HERTZ, "Frequency", "Hz", 0.0, setup.resolution_hz)
        describe = (f"{setup.window_info().pulse_name}, {setup.shown_lines} lines, span "
                    f"{setup.span_hz:g} Hz, {averaging_text(setup, s.n_averages)}")
        common: dict[str, Any] = dict(binary=binary, id3=_when(run), id4=f"vibrobench {run.mode} run {Path(run.path).name}",
                      id5=describe, abscissa=abscissa)
        if isinstance(s, Spectrum):
            measurement = _measurement(run, s.channel)
            sets.append(_dataset(
                id1=f"{'Autospectrum' if s.kind == 'autospectrum' else 'PSD'}({s.channel})",
                id2=f"{measurement} [{s.units}]" + (" rms^2 per line" if s.kind == "autospectrum" else ""),
                func_type=AUTOSPECTRUM if s.kind == "autospectrum" else PSD, node=nodes.get(s.channel, 0), measurement=measurement,
                units=s.units, power=2, data=np.asarray(s.values, dtype=np.float64), **common))
        elif isinstance(s, CrossSpectra):
            out_m, in_m = _measurement(run, s.output), _measurement(run, s.input)
            ref = (nodes.get(s.input, 0), _direction(in_m))
            sets.append(_dataset(
                id1=f"FRF({s.output}/{s.input}) H1", id2=f"{out_m}/{in_m} [{s.frf_units}]",
                func_type=FRF, node=nodes.get(s.output, 0), measurement=out_m, units=s.frf_units,
                reference=ref, denominator=(in_m, s.units_x), data=np.asarray(s.h1, dtype=np.complex128),
                **common))
            sets.append(_dataset(
                id1=f"Coherence({s.output}/{s.input})", id2="coherence [1]", func_type=COHERENCE,
                node=nodes.get(s.output, 0), measurement="", units="", reference=ref,
                data=np.nan_to_num(np.asarray(s.coherence, dtype=np.float64)), **common))
        else:  # pragma: no cover - the CLI hands only these two
            raise TypeError(f"cannot export {type(s).__name__} as UFF58")
    _write(path, sets)
    return []


def write_spectra_binary(path: Path, run: Run, spectra: list) -> list[str]:
    """:func:`write_spectra` in UFF's binary form."""
    return write_spectra(path, run, spectra, binary=True)


def _dataset(*, binary: bool, id1: str, id2: str, id3: str, id4: str, id5: str, func_type: int,
             node: int, measurement: str, units: str, abscissa: tuple, data: np.ndarray,
             power: int = 1, reference: tuple[int, int] = (0, 0),
             denominator: tuple[str, str] | None = None) -> dict:
    a_type, a_label, a_units, a_min, a_inc = abscissa
    length_exp, force_exp = _EXPONENTS.get(units.split("^")[0].split("/")[0] if power > 1 else units, (0, 0))
    dataset = pyuff.prepare_58(
        binary=int(binary), id1=id1[:80], id2=id2[:80], id3=id3, id4=id4[:80], id5=id5[:80],
        func_type=func_type, rsp_node=int(node), rsp_dir=_direction(measurement),
        ref_node=int(reference[0]), ref_dir=int(reference[1]),
        ord_data_type=COMPLEX_DOUBLE if np.iscomplexobj(data) else REAL_DOUBLE,
        num_pts=int(data.size), abscissa_spacing=1, abscissa_min=float(a_min), abscissa_inc=float(a_inc),
        abscissa_spec_data_type=a_type, abscissa_axis_units_lab=a_units,
        ordinate_spec_data_type=_DATA_TYPE.get(measurement, 1 if measurement else 0),
        ordinate_len_unit_exp=length_exp * power, ordinate_force_unit_exp=force_exp * power,
        ordinate_axis_units_lab=units[:20],
        orddenom_spec_data_type=_DATA_TYPE.get(denominator[0], 0) if denominator else 0,
        orddenom_axis_units_lab=denominator[1][:20] if denominator else "",
        rsp_ent_name=id1.split('(')[-1].split('/')[0].rstrip(')')[:10] or 'NONE',
        data=data)
    dataset["x"] = a_min + a_inc * np.arange(data.size)
    # the axis labels pyuff writes beside the units (prepare_58 does not take them)
    dataset.update(abscissa_axis_lab=a_label, ordinate_axis_lab=(measurement or "coherence")[:20],
                   orddenom_axis_lab=denominator[0][:20] if denominator else "NONE")
    return dataset


def _write(path: Path, sets: list[dict]) -> None:
    """Write ``sets`` to ``path`` with pyuff; a failed write raises its own ``OSError``.

    pyuff turns any error inside a dataset's writer into ``Exception('Error writing data-set
    #58')``: a full disk would be a bare Exception (a traceback) instead of the ``ENOSPC`` that
    :func:`analysis.base.atomic.atomic_target` reports in one line. The ``OSError`` behind it is
    raised instead.
    """
    path.unlink(missing_ok=True)  # the atomic temporary: pyuff appends to an existing file
    uff = pyuff.UFF(str(path))
    try:
        uff.write_sets(sets, mode="add")
    except OSError:
        raise
    except Exception as exc:
        cause = _os_error_behind(exc)
        if cause is None:
            raise
        raise cause from None


def _os_error_behind(exc: BaseException) -> OSError | None:
    """The ``OSError`` a library's own exception was raised while handling, if any."""
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, OSError):
            return cur
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return None


def _nodes(run: Run) -> dict[str, int]:
    return {name: i + 1 for i, name in enumerate(run.channels)}


def _direction(measurement: str) -> int:
    return 3 if measurement in _MOTION else 0


def _measurement(run: Run, channel: str) -> str:
    c = run.channels.get(channel)
    return c.measurement if c is not None else ""


def _when(run: Run) -> str:
    try:
        stamp = datetime.fromisoformat(run.start_time.replace("Z", "+00:00"))
    except ValueError:
        return run.start_time[:80]
    return stamp.astimezone(UTC).strftime("%d-%b-%y %H:%M:%S")
