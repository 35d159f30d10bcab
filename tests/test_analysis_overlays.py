"""Overlays that read: one legend outside the axes, a title naming what differs, and a spectrum
axis set by the runs that have a line (issue 25, item 4).
"""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from synth import simulated_style_run

from analysis import plots, read_run
from analysis.plots import overlay_title
from bench.cli import cli


@pytest.fixture
def figures(monkeypatch):
    """The figures bench plot writes, kept (open) for a look at their axes and legend."""
    kept = []
    save = plots._save

    def keep(fig, png):
        kept.append(fig)
        fig.canvas.draw()  # the legend's and axes' places as written
        return save(fig, png)

    monkeypatch.setattr(plots, "_save", keep)
    return kept


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("overlay")
    t = np.arange(int(2 * 8192)) / 8192.0
    return [simulated_style_run(folder / "a.h5", fs=8192.0, frequency_hz=40.0, supply_bar=1.4, seed=1),
            simulated_style_run(folder / "b.h5", fs=8192.0, frequency_hz=48.0, supply_bar=1.8, seed=2),
            # a lid that never lifts: noise around the seat, no line
            simulated_style_run(folder / "c.h5", fs=8192.0, lift=np.zeros_like(t), supply_bar=1.05, seed=3)]


def test_the_title_names_what_differs_and_what_is_shared(runs):
    loaded = [read_run(p) for p in runs]
    assert overlay_title(loaded) == "P1 1.40 | 1.80 | 1.05 bar; all: H_z 1.00 mm, gamma 29 deg"
    assert overlay_title(loaded[:1]) == "P1 1.40 bar, H_z 1.00 mm, gamma 29 deg"
    assert overlay_title([loaded[0], loaded[0]]).startswith("same settings (P1 1.40 bar")


def test_three_runs_overlaid_one_without_a_line(runs, tmp_path, figures):
    out = tmp_path / "o.png"
    result = CliRunner().invoke(cli, ["plot", *map(str, runs), "-o", str(out)])
    assert result.exit_code == 0, result.output
    [fig] = figures
    assert fig._suptitle.get_text().startswith("P1 1.40 | 1.80 | 1.05 bar")
    a_full, a_zoom, a_spec, a_spin = fig.axes
    # the spectrum axis is the lines' (20 x the highest, 48 Hz), not the silent run's whole span (3200 Hz)
    assert a_spec.get_xlim()[1] == pytest.approx(20 * 48.0, rel=1e-3)
    assert all(np.max(line.get_xdata()) <= 20 * 48.0 * 1.001 for line in a_spec.get_lines())
    # one legend, for the figure, below every axes: it covers no data
    [legend] = fig.legends
    assert not any(a.get_legend() for a in fig.axes)
    texts = [t.get_text() for t in legend.get_texts()]
    assert len(texts) == 3 and "40.0" in texts[0] and "no oscillation" in texts[2]
    box = legend.get_window_extent()
    assert all(box.y1 <= a.get_tightbbox().y0 + 1 for a in (a_spec, a_spin))
