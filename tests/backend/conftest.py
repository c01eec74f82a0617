"""Fixtures for the service tests: real SQLite files in a temp data dir (`data_dir`, `server`
and `client` from tests/conftest.py), real `mrec worker` processes, and the demo's storage-box
dump fused once a run (`demo_storage_box_fused`; each module serves its own copy)."""

from __future__ import annotations

import pytest
from server_testkit import FusedDataDir, WorkerProcess, fused_once_per_run

from backend.settings import load_settings


@pytest.fixture
def settings(data_dir):
    return load_settings(data_dir, lease_s=2.0)


@pytest.fixture
def spawn_worker(data_dir):
    procs: list[WorkerProcess] = []

    def spawn(*extra: str) -> WorkerProcess:
        w = WorkerProcess(data_dir, *extra)
        procs.append(w)
        return w

    yield spawn
    for w in procs:
        w.stop()


@pytest.fixture(scope="session")
def demo_storage_box_fused(tmp_path_factory) -> FusedDataDir:
    """The demo's storage-box dump (backend/commands/demo.py's ingest path: calibrated board,
    fragile profile, format-2 dump with event bursts; seed 3, the shortest trip at 0.05) fused
    and its trip detected by the worker's code, once a run (server_testkit.fused_once_per_run:
    one build for all xdist workers); `sim` is its simulation (the truth). Copy it (`copy_to`)
    before serving or writing: other modules read the same one."""
    return fused_once_per_run(tmp_path_factory, "demo-storage-box", _fuse_demo_storage_box)


def _fuse_demo_storage_box(run_dir) -> FusedDataDir:
    """The demo's ingest path on a new data dir in `run_dir`, its queue processed here."""
    from backend_testkit import process_queue

    from backend.application import Application
    from backend.commands.demo import ingest_scenario
    from backend.permissions import Actor

    data_dir = run_dir / "data"
    data_dir.mkdir()
    settings = load_settings(data_dir)
    application = Application(settings)
    try:
        res, sim, _ = ingest_scenario(application, Actor.system("demo"), "storage-box", 3, 0.05)
    finally:
        application.close()
    assert process_queue(settings) >= 1
    return FusedDataDir(data_dir, res.dump["id"], sim)
