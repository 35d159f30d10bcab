"""Writers that cannot lose a run, and full disks in one line (issue 22: D9, D10, D12, D16, D17, D18).

A second writer is injected where the real race puts it: the target appears after the
command's check and before its last step (during the simulation, or while the file itself
is written). Full disks are injected where the program meets the system: the ``open`` of the
library that writes the file (pyuff, scipy, pandas) hands out a file whose writes fail with
``ENOSPC`` half-way, as a full disk does. Every case asserts the exit status, one ``error:``
line, and what is left on disk.
"""

from __future__ import annotations

import ast
import builtins
import errno
import importlib
import inspect
import os
import pickle
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import pytest
from bench_cli import invoke, one_line

import analysis.base.atomic
from analysis.base.atomic import TargetExists, WriteError, atomic_target, atomic_targets
from bench.studies.sweep import read_journal, run_task

FAST = ["--duration", "0.25", "--sample-rate", "4096"]
ROOT = Path(__file__).resolve().parents[1]
MEANWHILE = "file exists (written by another process while this one worked); use --force to replace it"




def temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def seed_of(path: Path) -> int:
    with h5py.File(path) as h5:
        return int(h5["entry/settings/seed"][()])


@pytest.fixture(scope="module")
def other_run(tmp_path_factory) -> Path:
    """What the other writer puts under the name: a run of seed 2."""
    path = tmp_path_factory.mktemp("other") / "other.h5"
    result = invoke("run", "--seed", 2, *FAST, "--out", path)
    assert result.exit_code == 0, result.output
    return path


@pytest.fixture(scope="module")
def csv_source(tmp_path_factory) -> Path:
    src = tmp_path_factory.mktemp("src") / "rec.csv"
    src.write_text("time [s],z [mm]\n" + "".join(f"{i / 1000},{(i % 20) / 10}\n" for i in range(1000)))
    return src


def appear_during(monkeypatch, target: str, path: Path, content: Path) -> None:
    """Make ``target`` (module:attr) put ``content`` under ``path`` first, as another writer would.

    After the command's check and before its last step: the race of two writers, made certain.
    """
    module, attr = target.split(":")
    mod = importlib.import_module(module)
    original = getattr(mod, attr)

    def meanwhile(*args, **kwargs):
        if not path.exists():
            shutil.copy(content, path)
        return original(*args, **kwargs)

    monkeypatch.setattr(mod, attr, meanwhile)


# D9: two writers to one --out ------------------------------------------------------------

#: During the work (the CLI's check is past), and inside the writer (its own check is past too).
RUN_MOMENTS = ["bench.stand.acquisition:simulate", "analysis.base.atomic:write_bytes"]


@pytest.mark.parametrize("moment", RUN_MOMENTS)
def test_a_run_file_written_meanwhile_is_refused_without_force(tmp_path, monkeypatch, other_run, moment):
    out = tmp_path / "run.h5"
    appear_during(monkeypatch, moment, out, other_run)
    result = invoke("run", "--seed", 1, *FAST, "--out", out)
    assert result.exit_code == 2, result.output
    assert one_line(result) == f"error: --out {out}: {MEANWHILE}"
    assert result.stdout == ""  # no summary: this run was not written
    assert seed_of(out) == 2 and temporaries(tmp_path) == []


@pytest.mark.parametrize("moment", RUN_MOMENTS)
def test_with_force_the_last_writer_wins_and_says_so(tmp_path, monkeypatch, other_run, moment):
    out = tmp_path / "run.h5"
    appear_during(monkeypatch, moment, out, other_run)
    result = invoke("run", "--seed", 1, *FAST, "--out", out, "--force")
    assert result.exit_code == 0, result.output
    assert result.stderr.splitlines() == [f"note: replaced {out}, written meanwhile by another process"]
    assert seed_of(out) == 1 and temporaries(tmp_path) == []


def test_force_over_a_file_that_was_there_before_says_nothing(tmp_path, other_run):
    out = tmp_path / "run.h5"
    shutil.copy(other_run, out)
    result = invoke("run", "--seed", 1, *FAST, "--out", out, "--force")
    assert result.exit_code == 0 and result.stderr == "", result.output
    assert seed_of(out) == 1


def test_a_real_second_run_finishing_first_is_not_lost(tmp_path, monkeypatch):
    """The race itself: another ``bench run`` process writes the file while this one simulates."""
    out = tmp_path / "run.h5"
    from bench.stand import acquisition

    original = acquisition.simulate

    def simulate_while_another_runs(settings, **options):
        done = subprocess.run([sys.executable, "-m", "bench", "run", "--seed", "2", *FAST, "--out", str(out)],
                              capture_output=True, text=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert done.returncode == 0, done.stderr
        return original(settings, **options)

    monkeypatch.setattr(acquisition, "simulate", simulate_while_another_runs)
    result = invoke("run", "--seed", 1, *FAST, "--out", out)
    assert result.exit_code == 2 and one_line(result) == f"error: --out {out}: {MEANWHILE}"
    assert seed_of(out) == 2 and temporaries(tmp_path) == []


@pytest.mark.parametrize("moment", ["analysis.exchange.importers:read_source", "analysis.base.atomic:write_bytes"])
def test_an_import_written_meanwhile_is_refused_without_force(tmp_path, monkeypatch, other_run, csv_source, moment):
    out = tmp_path / "rec.h5"
    appear_during(monkeypatch, moment, out, other_run)
    result = invoke("import", csv_source, "-o", out)
    assert result.exit_code == 2, result.output
    assert one_line(result) == f"error: {out}: file: {MEANWHILE}"
    assert seed_of(out) == 2 and temporaries(tmp_path) == []
    result = invoke("import", csv_source, "-o", out, "--force")  # the file is there now: replaced silently
    assert result.exit_code == 0 and result.stderr == "", result.output


def test_an_import_with_force_replacing_a_file_written_meanwhile_says_so(tmp_path, monkeypatch, other_run,
                                                                        csv_source):
    out = tmp_path / "rec.h5"
    appear_during(monkeypatch, "analysis.exchange.importers:read_source", out, other_run)
    result = invoke("import", csv_source, "-o", out, "--force")
    assert result.exit_code == 0, result.output
    assert result.stderr.splitlines() == [f"note: replaced {out}, written meanwhile by another process"]
    with h5py.File(out) as h5:
        assert h5["entry/mode"][()].decode() == "measured"


@pytest.mark.parametrize("args, option", [
    (["export", "{run}", "--to", "csv", "-o", "{out}.csv"], "-o"),
    (["export", "{run}", "--to", "uff58", "-o", "{out}.uff"], "-o"),
    (["spectrum", "{run}", "--lines", "100", "--channel", "displacement", "--out", "{out}.csv"], "--out"),
    (["spectrum", "{run}", "--lines", "100", "--channel", "displacement", "--out", "{out}.png"], "--out"),
    (["plot", "{run}", "-o", "{out}.png"], "-o"),
])
def test_every_file_a_user_names_is_refused_when_written_meanwhile(tmp_path, monkeypatch, other_run, args, option):
    """One mechanism for every writer: the target appears just before the last step."""
    args = [a.format(run=other_run, out=tmp_path / "x") for a in args]
    out = Path(args[-1])
    appear_during(monkeypatch, "analysis.base.atomic:_commit", out, other_run)
    result = invoke(*args)
    assert result.exit_code == 2, result.output
    assert one_line(result) == f"error: {option} {out}: {MEANWHILE}"
    assert out.read_bytes() == other_run.read_bytes() and temporaries(tmp_path) == []


def test_the_last_step_links_and_never_replaces(tmp_path):
    target = tmp_path / "x.txt"
    with pytest.raises(TargetExists) as caught:
        with atomic_target(target, replace=False) as tmp:
            tmp.write_text("mine")
            target.write_text("theirs")
    assert str(caught.value) == f"{target}: {MEANWHILE}"
    assert target.read_text() == "theirs" and temporaries(tmp_path) == []


def test_a_set_appears_whole_or_not_at_all(tmp_path):
    table, figure = tmp_path / "t.csv", tmp_path / "f.png"
    with pytest.raises(WriteError):
        with atomic_targets([table, figure]) as (t, f):
            t.write_text("table")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(TargetExists):
        with atomic_targets([table, figure], replace=False) as (t, f):
            t.write_text("table")
            f.write_text("figure")
            figure.write_text("theirs")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png"]  # the table did not appear alone


# D17: every error pickles ----------------------------------------------------------------

def _exception_classes() -> list[type[BaseException]]:
    """Every exception class the project defines (found in the source, then imported)."""
    found = []
    for package in ("analysis", "bench", "sensors"):
        for path in sorted((ROOT / package).rglob("*.py")):
            if path.name == "__main__.py":
                continue
            names = [n.name for n in ast.parse(path.read_text()).body if isinstance(n, ast.ClassDef)]
            if not names:
                continue
            module = importlib.import_module(".".join(path.relative_to(ROOT).with_suffix("").parts)
                                             .removesuffix(".__init__"))
            found += [c for n in names if isinstance(c := getattr(module, n), type) and issubclass(c, BaseException)]
    return found


#: A value for each constructor parameter, by name.
SAMPLE = {"path": Path("runs/x.h5"), "exc": OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)), "signum": 15,
          "written": Path("runs/x.h5"), "status": 404, "exit_code": 143, "setting": "mass"}


def _instance(cls: type[BaseException]) -> BaseException:
    params = list(inspect.signature(cls.__init__).parameters.values())[1:]
    if any(p.kind is p.VAR_POSITIONAL for p in params):
        return cls("one line")
    args = [SAMPLE.get(p.name, f"the {p.name}") for p in params if p.kind is p.POSITIONAL_OR_KEYWORD]
    kwargs = {p.name: SAMPLE.get(p.name, "x") for p in params if p.kind is p.KEYWORD_ONLY}
    return cls(*args, **kwargs)


def test_the_error_family_is_found():
    names = {c.__name__ for c in _exception_classes()}
    assert {"WriteError", "TargetExists", "Interrupted", "FileError", "RunFileError", "BenchError",
            "RunFailed", "ProfileError", "UnitError"} <= names


@pytest.mark.parametrize("cls", _exception_classes(), ids=lambda c: f"{c.__module__}.{c.__name__}")
def test_every_project_exception_survives_a_pickle_round_trip(cls):
    """A worker process sends its error back pickled; one that cannot be rebuilt breaks the pool."""
    exc = _instance(cls)
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is cls and str(back) == str(exc)
    assert vars(back) == vars(exc)


# D10, D12, D17: a process sweep ------------------------------------------------------------

SWEEP = ["sweep", "--pressure", "1.5,1.6,1.7,1.8", *FAST, "--executor", "processes", "--workers", "1",
         "--no-progress"]


def kill_own_worker_on_the_third_run(task):
    """A worker that dies by SIGKILL in its third run, its temporary file half written."""
    if task.index == 2:
        (task.path.parent / f".{task.path.name}.{os.getpid()}-abc123.tmp").write_bytes(b"\0" * 100)
        os.kill(os.getpid(), signal.SIGKILL)
    return run_task(task)  # the real one, imported before the test replaces it


def test_a_killed_worker_is_one_line_and_the_done_runs_are_kept(tmp_path, monkeypatch):
    # the pool's workers fork from this process and run this module's function
    monkeypatch.setattr("bench.studies.sweep.run_task", kill_own_worker_on_the_third_run)
    out = tmp_path / "sw"
    result = invoke(*SWEEP, "--out", out)
    assert result.exit_code == 1, result.output
    line = one_line(result)
    assert line == ("error: a worker process was killed by SIGKILL (out of memory, or killed?); "
                    "the runs finished before are kept, rerun to continue")
    assert sorted(read_journal(out)) == [0, 1]  # one worker, in order: the runs before the kill
    assert temporaries(out) == []  # D12: the killed writer's temporary went with the sweep's end
    monkeypatch.undo()
    again = invoke(*SWEEP, "--out", out)
    assert again.exit_code == 0, again.output
    assert sorted(read_journal(out)) == [0, 1, 2, 3]


def test_a_full_disk_under_a_process_sweep_is_the_workers_line(tmp_path, monkeypatch):
    def write_half_then_fail(tmp, data):
        with open(tmp, "wb") as fh:
            fh.write(memoryview(data)[: len(data) // 2])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(analysis.base.atomic, "write_bytes", write_half_then_fail)  # in the forked workers too
    out = tmp_path / "sw"
    result = invoke(*SWEEP, "--out", out)
    assert result.exit_code == 1, result.output
    assert one_line(result).endswith("No space left on device; nothing written")
    assert temporaries(out) == []


# D16, D18 and the exit codes: full disks ---------------------------------------------------

class _FullDiskFile:
    """A file whose first write stores half its data and then fails with ENOSPC."""

    def __init__(self, fh):
        self._fh = fh

    def write(self, data):
        self._fh.write(data[: len(data) // 2])
        self._fh.flush()
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def __getattr__(self, name):
        return getattr(self._fh, name)

    def __iter__(self):
        return iter(self._fh)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._fh.close()


def full_disk_for(monkeypatch, module) -> None:
    """``module``'s files (opened by its ``open``) are on a full disk."""
    def open_on_full_disk(file, mode="r", *args, **kwargs):
        fh = builtins.open(file, mode, *args, **kwargs)
        return _FullDiskFile(fh) if any(c in mode for c in "wa") else fh

    monkeypatch.setattr(module, "open", open_on_full_disk, raising=False)


@pytest.mark.parametrize("args, writer", [
    (["export", "{run}", "--to", "uff58", "-o", "{out}.uff"], "pyuff.pyuff"),
    (["export", "{run}", "--to", "uff58", "--binary", "-o", "{out}.uff"], "pyuff.datasets.dataset_58"),
    (["spectrum", "{run}", "--lines", "100", "--channel", "displacement", "--out", "{out}.uff"], "pyuff.pyuff"),
    (["export", "{run}", "--to", "csv", "-o", "{out}.csv"], "pandas.io.common"),
    (["export", "{run}", "--to", "mat", "-o", "{out}.mat"], "analysis.exchange.exporters.pulse_mat"),
])
def test_an_export_on_a_full_disk_is_one_line_exit_1_and_no_file(tmp_path, monkeypatch, other_run, args, writer):
    args = [a.format(run=other_run, out=tmp_path / "x") for a in args]
    full_disk_for(monkeypatch, importlib.import_module(writer))
    result = invoke(*args)
    assert result.exit_code == 1, result.output
    line = one_line(result)
    assert line == f"error: cannot write {args[-1]}: No space left on device; nothing written"
    assert list(tmp_path.iterdir()) == []


def test_a_continuation_on_a_full_disk_writes_neither_table_nor_figure(tmp_path, monkeypatch):
    from bench.studies import orbit_figures, orbits

    monkeypatch.setattr(orbit_figures, "diagram", lambda s, name, lo, hi, step: orbits.Diagram(
        parameter=name, floats=(), lift_off=(), hopf=(), branches=()))  # the figure is what fails here

    def savefig_on_full_disk(d, png, *args, **kwargs):
        Path(png).write_bytes(b"\x89PNG half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(orbit_figures, "plot_diagram", savefig_on_full_disk)
    result = invoke("stability", "--continue", "pressure:1.28:1.32:0.02", "--out", tmp_path)
    assert result.exit_code == 1, result.output
    assert "No space left on device; nothing written" in one_line(result)
    assert list(tmp_path.iterdir()) == []


def test_a_read_only_output_folder_is_bad_input_for_import_as_for_run(tmp_path, monkeypatch, csv_source):
    """A read-only mount: ``access`` says so even to root (EROFS); both commands exit 2 before any work."""
    folder = tmp_path / "ro"
    folder.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: False if Path(p) == folder else real(p, mode, **kw))
    run = invoke("run", *FAST, "--out", folder / "x.h5")
    imported = invoke("import", csv_source, "-o", folder / "y.h5")
    assert (run.exit_code, imported.exit_code) == (2, 2), (run.output, imported.output)
    assert one_line(run) == f"error: --out {folder / 'x.h5'}: folder {folder} is not writable"
    assert one_line(imported) == f"error: -o {folder / 'y.h5'}: folder {folder} is not writable"
    assert list(folder.iterdir()) == []


def test_a_signal_while_a_deferral_ends_is_still_raised(monkeypatch):
    # the worst moment: a SIGTERM while the deferral puts the handlers back (the first one
    # restored, the second not yet); it must not be dropped, whichever handler receives it
    from analysis.base.atomic import Interrupted, deferred_signals

    real = signal.signal
    restored: list[int] = []

    def restoring(signum, handler):
        previous = real(signum, handler)
        if handler is not analysis.base.atomic._record and not restored:
            restored.append(signum)
            os.kill(os.getpid(), signal.SIGTERM)  # delivered before the next restore
        return previous

    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    # the command line's own handler for SIGTERM, as while a command runs
    real(signal.SIGTERM, analysis.base.atomic.interrupt_handler)
    try:
        monkeypatch.setattr(signal, "signal", restoring)
        with pytest.raises(Interrupted) as caught, deferred_signals():
            pass
        assert caught.value.signum == signal.SIGTERM and restored == [signal.SIGINT]
    finally:
        monkeypatch.undo()
        for sig, handler in saved.items():
            signal.signal(sig, handler)
        analysis.base.atomic.unhandled_signal(clear=True)


def test_a_deferral_whose_end_a_signal_cuts_short_leaves_the_next_one_whole(monkeypatch):
    # a Ctrl-C just as the deferral has put SIGINT's handler back: that handler raises before the
    # end is done; 0.7.0 then left SIGTERM on the recorder and the deferral as if still held, so
    # every later deferral in the process held nothing (a probe's Ctrl-C was dropped: its wait ran
    # to the deadline)
    from analysis.base import atomic
    from analysis.base.atomic import Interrupted, deferred_signals

    real = signal.signal
    cut: list[int] = []

    def restoring(signum, handler):
        previous = real(signum, handler)
        if signum == signal.SIGINT and handler is not atomic._record and not cut:
            cut.append(signum)
            os.kill(os.getpid(), signal.SIGINT)  # the restored handler runs before the next step
        return previous

    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    real(signal.SIGINT, signal.default_int_handler)
    real(signal.SIGTERM, atomic.interrupt_handler)
    try:
        monkeypatch.setattr(signal, "signal", restoring)
        with pytest.raises(KeyboardInterrupt), deferred_signals():
            pass
        assert cut == [signal.SIGINT]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        assert signal.getsignal(signal.SIGTERM) is atomic.interrupt_handler
        assert not atomic._active
        with pytest.raises(Interrupted) as caught, deferred_signals():
            os.kill(os.getpid(), signal.SIGINT)
            held = True  # reached: the signal is held to the block's end, not raised here
        assert held and caught.value.signum == signal.SIGINT
    finally:
        monkeypatch.undo()
        for sig, handler in saved.items():
            signal.signal(sig, handler)
        atomic.unhandled_signal(clear=True)
