"""The ``bench`` group is lazy: it lists every command with its one-line help without importing
it, and no command's ``--help`` imports a numerical library.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from click.testing import CliRunner

from bench.cli import cli
from bench.cli.analyze import FORMAT_NAMES
from bench.cli.group import COMMANDS, load, short_help

HEAVY = ("numpy", "scipy", "h5py", "numba", "pandas", "rerun", "matplotlib", "dask", "pyuff")
PROBE = """
import atexit, sys
atexit.register(lambda: print("HEAVY=" + ",".join(m for m in {heavy!r} if m in sys.modules), file=sys.stderr))
sys.argv = ["bench", *{args!r}]
from bench.entry import main
main()
"""


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_the_group_reads_each_commands_own_one_line_help_from_its_source(name):
    command = load(name)
    first_paragraph = " ".join((command.help or "").split("\n\n")[0].split())
    assert short_help(name) == first_paragraph and len(first_paragraph) > 20


def test_the_group_lists_every_command_with_its_help():
    result = CliRunner().invoke(cli, ["--help"])
    assert result.exit_code == 0
    for name in COMMANDS:
        assert name in result.output
        assert " ".join(result.output.split()).count(short_help(name)) == 1


@pytest.mark.parametrize("args", [["--help"], *([name, "--help"] for name in sorted(COMMANDS))])
def test_help_imports_no_numerical_library(args):
    proc = subprocess.run([sys.executable, "-c", PROBE.format(heavy=HEAVY, args=args)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "Usage: bench" in proc.stdout
    assert "HEAVY=\n" in proc.stderr, proc.stderr


def test_an_unknown_command_is_one_line_and_exit_2():
    proc = subprocess.run([sys.executable, "-m", "bench", "no-such-command"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: ") and proc.stderr.count("\n") == 1


def test_the_import_formats_written_out_are_the_importers():
    from analysis.exchange.exporters import FORMATS as EXPORTERS
    from analysis.exchange.importers import ALIASES, FORMATS
    from bench.cli.analyze import IMPORTERS
    from bench.cli.reading import FILE_FORMATS, FORMAT_ALIASES

    assert FORMAT_NAMES == tuple(sorted(FORMATS))
    # one list of names on import and export, the importers' own names aliases on both
    assert tuple(IMPORTERS) == FILE_FORMATS and set(FILE_FORMATS) <= set(EXPORTERS)
    assert ALIASES == {k: v for k, v in IMPORTERS.items() if k != v}
    assert FORMAT_ALIASES == {v: k for k, v in ALIASES.items()}


def test_a_bench_error_no_command_caught_is_one_line_with_its_exit_status(monkeypatch):
    from bench.cli.group import BenchGroup
    from bench.errors import BadInput, BenchError

    for error, status in ((BadInput("bad input", setting="mass"), 2), (BenchError("work failed"), 1)):
        group = BenchGroup("bench")

        @group.command("fail")
        def fail(error=error):
            raise error

        with pytest.raises(SystemExit) as exited:
            group.main(["fail"], prog_name="bench")
        assert exited.value.code == status


def test_a_settings_error_names_its_setting():
    from bench.stand.settings import RunSettings, SettingsError

    with pytest.raises(SettingsError) as info:
        RunSettings(supply_pressure=50e5)
    assert info.value.setting == "supply_pressure" and info.value.exit_code == 2
    with pytest.raises(SettingsError) as info:
        RunSettings(sample_rate=1000.0)
    assert info.value.setting == "sample_rate"
