"""``bench -q`` says nothing but results and errors; ``bench -v`` says what long work does even off a terminal.

Through CliRunner, whose stderr is not a terminal: by default a command's stderr there is empty.
"""

from __future__ import annotations

from bench_cli import invoke

RUN = ("run", "--duration", "0.3", "--sample-rate", "4096", "--seed", "3")
SWEEP = ("sweep", "--pressure", "1.6,1.9", "--duration", "0.3", "--sample-rate", "4096", "--executor", "inprocess")


def test_a_run_says_what_it_simulates_with_v_and_nothing_by_default_off_a_terminal(tmp_path):
    plain = invoke(*RUN, "--out", tmp_path / "a.h5")
    assert plain.exit_code == 0 and plain.stderr == ""
    verbose = invoke("-v", *RUN, "--out", tmp_path / "b.h5")
    assert verbose.exit_code == 0
    assert verbose.stderr.splitlines() == ["simulating 0.3 s of the stand at 4096 Hz, seed 3"]
    assert verbose.stdout == plain.stdout.replace("a.h5", "b.h5")  # the results are the same
    quiet = invoke("-q", "-v", *RUN, "--out", tmp_path / "c.h5")  # -q wins
    assert quiet.exit_code == 0 and quiet.stderr == ""


def test_a_sweep_prints_a_line_per_run_with_v_and_no_bar_with_q(tmp_path):
    verbose = invoke("-v", *SWEEP, "--out", tmp_path / "v")
    assert verbose.exit_code == 0, verbose.output
    assert [line for line in verbose.stderr.splitlines() if line.startswith("sweep:")] == [
        "sweep: 1/2 runs done", "sweep: 2/2 runs done"]
    quiet = invoke("-q", *SWEEP, "--out", tmp_path / "q")
    assert quiet.exit_code == 0 and quiet.stderr == ""


def test_the_group_help_names_both():
    result = invoke("--help")
    assert "-q, --quiet" in result.stdout and "-v, --verbose" in result.stdout
