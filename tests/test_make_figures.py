"""The README's pictures are made by a documented command from today's code (docs/make_figures.py)."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _make_figures():
    spec = importlib.util.spec_from_file_location("make_figures", ROOT / "docs" / "make_figures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_the_readme_figures_are_drawn_by_the_commands_a_user_runs(tmp_path):
    figures = _make_figures()
    # the command as the README runs it, on a short run and a 2 x 2 map
    paths = figures.readme(tmp_path, duration_s=0.5, map_axes=("--pressure", "1.3,1.8", "--tightening", "0,1"))
    assert [p.name for p in paths] == ["run.png", "map.png"]
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_the_readme_names_the_command_that_draws_its_pictures():
    readme = (ROOT / "README.md").read_text()
    assert "docs/img/run.png" in readme and "docs/img/map.png" in readme
    assert "python docs/make_figures.py readme" in readme
    assert _make_figures().README_MAP == ("--pressure", "1.1:2.5:0.1", "--tightening", "0:2:0.25")
