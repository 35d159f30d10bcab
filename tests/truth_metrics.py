"""Exact-signal metrics of a simulated trajectory, for model tests (the true lift has no noise)."""

import math

import numpy as np


def steady(y: np.ndarray, fs: float, window: float = 0.5) -> dict:
    """Peak-to-peak lift [m], frequency by upward mean crossings [Hz], mean w [rad/s] over the last window."""
    tail = y[-int(window * fs):]
    z = tail[:, 0]
    zc = z - z.mean()
    up = np.nonzero((zc[:-1] < 0) & (zc[1:] >= 0))[0]
    t = (up - zc[up] / (zc[up + 1] - zc[up])) / fs
    f = (t.size - 1) / (t[-1] - t[0]) if t.size > 2 else math.nan
    return {"pp": float(z.max() - z.min()), "f": float(f), "w": float(tail[:, 3].mean())}


def sustained(y: np.ndarray, fs: float) -> bool:
    """Peak-to-peak over the last 0.25 s is at least 80 % of that over the 0.25 s before, and > 20 um."""
    n = int(0.25 * fs)
    last, before = y[-n:, 0], y[-2 * n:-n, 0]
    pp_last = last.max() - last.min()
    return bool(pp_last > 20e-6 and pp_last >= 0.8 * (before.max() - before.min()))
