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


#: A process pool's map with the command line's interrupt handler, and a Ctrl-C arriving in the parent
#: just as a worker has been forked (an after-fork callback sends it, as a key pressed then would).
_CTRL_C_AT_FORK = """
import os, signal, sys
from analysis.base.atomic import Interrupted, interrupt_handler
from bench.studies.executors import Executor
signal.signal(signal.SIGINT, interrupt_handler)
os.register_at_fork(after_in_parent=lambda: os.kill(os.getpid(), signal.SIGINT))
try:
    list(Executor("processes", 2).map(abs, [-1, -2, -3]))
except Interrupted:
    print("interrupted")
    sys.exit(130)
print("finished")
"""


def test_a_ctrl_c_as_the_pool_forks_its_workers_is_raised_not_printed_and_dropped():
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", _CTRL_C_AT_FORK], capture_output=True, text=True, timeout=120)
    assert (done.returncode, done.stdout.strip()) == (130, "interrupted"), done.stderr
    assert "Exception ignored" not in done.stderr and "Traceback" not in done.stderr, done.stderr
