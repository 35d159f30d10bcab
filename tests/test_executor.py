"""One executor factory and one set of executor options for every study command."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from bench.cli import cli
from bench.cli.options import EXECUTOR_KINDS as CLI_KINDS
from bench.studies.executors import AUTO_INPROCESS_BELOW, EXECUTOR_KINDS, make_executor
from bench.studies.sweep_grid import SweepError


def test_the_options_offer_what_the_factory_takes():
    assert CLI_KINDS == EXECUTOR_KINDS


@pytest.mark.parametrize(("kind", "scheduler", "n_tasks", "expected"), [
    ("auto", None, AUTO_INPROCESS_BELOW - 1, "inprocess"),
    ("auto", None, AUTO_INPROCESS_BELOW, "processes"),
    ("processes", None, 1, "processes"),
    ("inprocess", None, 100, "inprocess"),
    ("processes", "tcp://127.0.0.1:1", 1, "dask"),  # a scheduler implies dask (not contacted here)
])
def test_the_factory_resolves_the_kind(kind, scheduler, n_tasks, expected):
    with make_executor(kind, 2, scheduler, n_tasks=n_tasks) as ex:
        assert ex.kind == expected and ex.workers == 2 and ex.scheduler == scheduler


def test_an_unknown_kind_names_the_setting():
    with pytest.raises(SweepError) as info, make_executor("cluster"):
        pass
    assert info.value.setting == "executor"


@pytest.mark.parametrize("command", ["sweep", "map", "paper", "calibrate"])
def test_every_study_command_has_the_same_executor_options(command):
    out = CliRunner().invoke(cli, [command, "--help"]).output
    for option in ("--executor", "--workers", "--scheduler"):
        assert option in out
    assert "[auto|inprocess|processes|dask]" in out
