from pathlib import Path

import click
import pytest

from bench.cli.analyze import analyze, import_cmd
from bench.frontend.module import Module
from bench.frontend.server import BackgroundServer
from bench.stand.settings import RunSettings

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


@pytest.fixture
def serve():
    """``serve(settings, **options)``: a module's servers in a thread, unpaced unless asked; every one started
    is stopped after the test (``bench serve``'s tests).
    """
    started = []

    def start(settings: RunSettings, **options) -> BackgroundServer:
        options.setdefault("realtime", False)
        server = BackgroundServer(Module(settings), **options).__enter__()
        started.append(server)
        return server

    yield start
    for server in started:
        server.__exit__(None, None, None)


@pytest.fixture
def processes():
    """The ``bench serve`` processes a test starts (append each): any still running is killed after it."""
    started = []
    yield started
    for proc in started:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
