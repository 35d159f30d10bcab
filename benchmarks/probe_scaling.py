"""Benchmark: the metadata probe on files of many attributes and groups (issue 22, D4).

Run from the repository root::

    .venv/bin/python benchmarks/probe_scaling.py [--attributes 10000 100000] [--groups 100000]

Builds, in a temporary folder, a small valid run file with N string attributes on ``/entry``
(compact storage, in the object header, as h5py writes by default; built only up to 10^4: h5py's
own writing of compact attributes is quadratic), N string attributes in a new group's dense
storage (``libver="latest"``), and N empty groups under ``/entry/instrument``. For each it times
:func:`analysis.runfiles.hdf5_probe.probe` (the forked child's whole walk), ``read_run`` with the probe
and ``read_run(probe_first=False)``, and prints one line per file and a JSON object last. A probe
that refuses a valid file prints its message instead of a time.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from analysis.base.channel import RecordedChannel
from analysis.base.errors import RunFileError
from analysis.runfiles.hdf5_probe import probe
from analysis.runfiles.reader import read_run
from analysis.runfiles.writer import write_run

#: The most compact attributes built: h5py writes each after a scan of all the others.
COMPACT_MAX = 10_000


def build(path: Path, kind: str, n: int) -> Path:
    """A valid run file with ``n`` string attributes (compact or dense) or ``n`` empty groups."""
    t = np.arange(4096) / 1024.0
    write_run(path, [RecordedChannel(name="displacement", data=1e-3 * np.sin(2 * np.pi * 40 * t),
                                 measurement="displacement", units="m", sample_rate=1024.0)], mode="measured")
    with h5py.File(path, "a", libver="latest" if kind == "dense" else "earliest") as h5:
        if kind == "groups":
            group = h5["entry/instrument"]
            for i in range(n):
                group.create_group(f"g{i:06d}")
            return path
        target = h5["entry"] if kind == "compact" else h5.require_group("entry/notes")
        for i in range(n):
            target.attrs[f"note_{i:06d}"] = f"value {i}"
    return path


def timed(call) -> float | str:
    start = time.perf_counter()
    try:
        call()
    except RunFileError as exc:
        return f"refused: {exc.reason}"
    return round(time.perf_counter() - start, 3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--attributes", type=int, nargs="*", default=[10_000, 100_000])
    parser.add_argument("--groups", type=int, nargs="*", default=[100_000])
    args = parser.parse_args()
    cases = [(kind, n) for n in args.attributes for kind in ("compact", "dense") if kind == "dense" or n <= COMPACT_MAX]
    cases += [("groups", n) for n in args.groups]
    results = []
    with tempfile.TemporaryDirectory() as folder:
        for kind, n in cases:
            path = build(Path(folder) / f"{kind}-{n}.h5", kind, n)
            row = {"file": f"{n} {'empty groups' if kind == 'groups' else kind + ' string attributes'}",
                   "probe_s": timed(lambda p=path: probe(p)),
                   "read_run_s": timed(lambda p=path: read_run(p)),
                   "read_run_unprobed_s": timed(lambda p=path: read_run(p, probe_first=False))}
            print(f"{row['file']}: probe {row['probe_s']} s, read_run {row['read_run_s']} s, "
                  f"unprobed {row['read_run_unprobed_s']} s", flush=True)
            results.append(row)
    print(json.dumps(results))


if __name__ == "__main__":
    main()
