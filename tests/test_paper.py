"""`bench paper`: its tables and figures, and their numbers equal bench run + bench analyze."""

import h5py
import pandas as pd
import pytest
from click.testing import CliRunner

from analysis.estimators.pipeline import analyze_file
from bench.cli import cli


@pytest.fixture(scope="module")
def paper_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    result = CliRunner().invoke(cli, ["paper", "--out", str(out), "--profile", "paper", "--executor", "processes",
                                      "--no-progress"])
    assert result.exit_code == 0, result.output
    return out


def test_paper_writes_its_tables_figures_and_report(paper_out):
    for name in ("table2.csv", "curves.csv", "fig4_run.png", "fig6_amplitude.png", "fig9_w.png", "report.md"):
        assert (paper_out / name).stat().st_size > 0, name
    t2 = pd.read_csv(paper_out / "table2.csv")
    assert list(t2["test"]) == [1, 2, 3, 4, 5, 6, 7]
    report = (paper_out / "report.md").read_text()
    assert "fig6_amplitude.png" in report and "| 3 |" in report


def test_table_numbers_are_those_of_bench_analyze_on_its_files(paper_out):
    t2 = pd.read_csv(paper_out / "table2.csv")
    for _, row in t2.iterrows():
        d = analyze_file(paper_out / row["file"]).to_dict()
        assert row["bench_pp_mm"] == pytest.approx(d["peak_to_peak_mm"], rel=1e-12)
        assert row["bench_f_hz"] == pytest.approx(d["frequency_hz"], rel=1e-12)


def test_bench_run_with_the_same_settings_and_seed_gives_the_same_numbers(paper_out, tmp_path):
    t2 = pd.read_csv(paper_out / "table2.csv")
    row = t2[t2["test"] == 3].iloc[0]
    with h5py.File(paper_out / row["file"]) as h5:
        seed = int(h5["entry/settings/seed"][()])
    out = tmp_path / "same.h5"
    result = CliRunner().invoke(cli, ["run", "--pressure", "1.8", "--tightening", "0.5", "--hole-angle", "25",
                                      "--profile", "paper", "--seed", str(seed), "--out", str(out)])
    assert result.exit_code == 0, result.output
    d = analyze_file(out).to_dict()
    assert d["peak_to_peak_mm"] == row["bench_pp_mm"] and d["frequency_hz"] == row["bench_f_hz"]
