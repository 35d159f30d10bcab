"""A seed's run and its analysis are the same bits whatever the CPU-specific code paths.

A run made on one x86-64 machine differed from the committed fixture on another from its
first sample (issue 21): the model's fitted polynomials came out of a least-squares solve
whose last bits follow the BLAS kernel OpenBLAS picks for the CPU, and numpy's transcendental
loops differ between SIMD levels (on AVX-512 machines its double-precision ones are SVML).
Each machine-dependent path that can be switched on this one is switched here, in a fresh
interpreter, and the run, the model's coefficients and the analysis must not move by a bit:

- ``OPENBLAS_CORETYPE``: another CPU's BLAS kernels (what an AVX-512 machine's SkylakeX
  kernels are to a Zen or Haswell one); before 0.6.0 this changed the coefficients;
- ``OPENBLAS_NUM_THREADS``: one BLAS thread against two (the dot products' order);
- ``NPY_DISABLE_CPU_FEATURES``: numpy's baseline loops instead of every SIMD level it
  dispatches to (AVX2, AVX-512), which changes its float32 cosine and its tanh here.

What cannot be switched here, the C library's variant for CPUs without FMA, is stated in
docs/runfile.md ("What is reproduced where") with its evidence.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from test_behaviour_fixture import SETTINGS

#: Prints one digest per part: the run's truth and channels, the model's fitted polynomials,
#: and the analysis of the run (every figure of its JSON).
_DIGESTS = f"""
import hashlib, json
import numpy as np
from bench.device import gas, model
from bench.stand.settings import RunSettings
from bench.stand.acquisition import simulate
from bench.stand.inmemory import analysis_run
from analysis.estimators.pipeline import analyze_run

def digest(*arrays):
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()

run = simulate(RunSettings(**{SETTINGS.__dict__!r}))
result = analyze_run(analysis_run(run))
print(json.dumps({{
    "truth": digest(run.truth),
    "channels": digest(*[c.data for c in run.channels]),
    "coefficients": digest(gas.flow_coefficients(1.4), model.port_coefficients()),
    "analysis": hashlib.sha256(json.dumps(result.to_dict(), sort_keys=True, default=str).encode()).hexdigest(),
}}))
"""

#: Every SIMD target numpy dispatches to on x86-64 (a target the CPU lacks is ignored).
_NUMPY_TARGETS = "X86_V3 X86_V4 AVX512_ICL AVX512_SPR AVX2 FMA3 AVX512F AVX512_SKX"

VARIANTS = {
    "another-blas-kernel": {"OPENBLAS_CORETYPE": "Prescott"},
    "one-blas-thread": {"OPENBLAS_NUM_THREADS": "1"},
    "numpy-baseline-loops": {"NPY_DISABLE_CPU_FEATURES": _NUMPY_TARGETS},
}


def _digests(extra: dict[str, str]) -> dict[str, str]:
    # the reference: two BLAS threads, this CPU's kernels (or the machine's own OPENBLAS_CORETYPE)
    # and every SIMD level numpy finds
    env = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
    env["OPENBLAS_NUM_THREADS"] = "2"
    env.update(extra)
    done = subprocess.run([sys.executable, "-c", _DIGESTS], capture_output=True, text=True, env=env, timeout=600,
                          cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def reference() -> dict[str, str]:
    return _digests({})


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_the_same_bits_on_another_code_path(reference, variant):
    assert _digests(VARIANTS[variant]) == reference
