from pathlib import Path

import click
import pytest

from analysis.cli import analyze, import_cmd

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
REAL = SHARED / "reference" / "real"


@pytest.fixture
def real_dir():
    if not REAL.is_dir():
        pytest.skip(f"real recordings not present: {REAL} is absent (the reference recordings sit beside a checkout, not in it)")
    return REAL


@pytest.fixture
def bench():
    """The analysis commands in a throwaway group: the analysis is tested without the simulator."""
    group = click.Group("bench")
    group.add_command(analyze)
    group.add_command(import_cmd)
    return group
