"""docs/api.md runs as it stands: its Python blocks are one session, executed in order; then the
command line with the same settings must give the numbers the in-memory analysis gave.
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "api.md"


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.DOTALL | re.MULTILINE)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """The namespace after every block of docs/api.md ran, in a fresh folder."""
    folder = tmp_path_factory.mktemp("api")
    blocks = python_blocks(DOC.read_text())
    assert len(blocks) >= 4
    namespace: dict = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(folder)
        for i, block in enumerate(blocks):
            exec(compile(block, f"docs/api.md block {i + 1}", "exec"), namespace)  # noqa: S102 - our own doc
    return folder, namespace


def test_the_documented_session_runs(session):
    _, ns = session
    assert ns["result"].oscillation == "sustained"
    assert list(ns["truth"].columns) == ["lift_m", "velocity_m_s", "angle_rad", "angular_velocity_rad_s",
                                         "chamber_pressure_pa", "supply_pressure_pa"]
    assert ns["truth"].attrs["units"]["chamber_pressure_pa"] == "Pa"
    # the probe's swing is the lid's: the channel in SI is the lift plus a stand-off
    true_swing_mm = (ns["steady"]["lift_m"].max() - ns["steady"]["lift_m"].min()) * 1e3
    assert ns["swing_mm"] == pytest.approx(true_swing_mm, rel=0.1)
    assert len(ns["table"]) == 3 and set(ns["table"]["oscillation"]) <= {"sustained", "decaying", "none"}


def test_the_command_line_gives_the_same_numbers(session):
    folder, ns = session
    bench = [sys.executable, "-m", "bench"]
    subprocess.run([*bench, "run", "--pressure", "1.8", "--tightening", "0.5", "--seed", "7", "--out", "cli.h5"],
                   cwd=folder, check=True, capture_output=True, timeout=600)
    out = subprocess.run([*bench, "analyze", "cli.h5", "--json"], cwd=folder, check=True, capture_output=True,
                         text=True, timeout=600).stdout
    from_cli = json.loads(out)
    memory = json.loads(json.dumps(ns["numbers"]))  # through JSON, as the command prints it
    assert {k: v for k, v in from_cli.items() if k != "file"} == {k: v for k, v in memory.items() if k != "file"}


def test_a_sweep_in_memory_gives_the_rows_of_bench_sweep(session, tmp_path):
    _, ns = session
    subprocess.run([sys.executable, "-m", "bench", "sweep", "--pressure", "1.5,1.8,2.1", "--tightening", "0.5",
                    "--duration", "1", "--sample-rate", "8192", "--seed", "1", "--results-only", "--no-progress",
                    "--executor", "inprocess", "--out", str(tmp_path / "s")],
                   check=True, capture_output=True, timeout=600)
    import pandas as pd

    cli = pd.read_csv(tmp_path / "s" / "results.csv").set_index("index")
    table = ns["table"]
    assert list(cli["oscillation"]) == list(table["oscillation"]) and list(cli["seed"]) == list(table["seed"])
    for column in ("amplitude_mm", "frequency_hz", "angular_velocity_rpm"):
        assert list(cli[column]) == pytest.approx(list(table[column]), rel=1e-12), column
