"""Fixtures for the viewer tests: a synthetic run folder written with the episode's writers."""

from __future__ import annotations

import faulthandler
import socket
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from viewer_synth import write_synthetic_run  # noqa: E402


HANG_GUARD_S = 180  # a viewer test that takes longer is hung: dump the stacks and exit


@pytest.fixture(autouse=True)
def _hang_guard():
    """No viewer test may block forever (a server thread, a paused live loop, a browser):
    past HANG_GUARD_S the stacks are dumped and the process exits instead of hanging CI."""
    faulthandler.dump_traceback_later(HANG_GUARD_S, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()


@pytest.fixture(scope="session")
def synth_run_dir(tmp_path_factory) -> Path:
    return write_synthetic_run(tmp_path_factory.mktemp("viewer") / "run", n_steps=80, n_peds=5, K=48, R=12, T=20)


@pytest.fixture(scope="session")
def run_data(synth_run_dir):
    from viewer.data import load_run

    return load_run(synth_run_dir)


@pytest.fixture
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
