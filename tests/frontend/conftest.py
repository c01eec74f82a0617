"""Fixtures for the dashboard tests: the settings of the real server (tests/conftest.py's, in
this process, so the tests can look at its viser servers) on a temp data dir, a real
`mrec worker` process, and Debian's Chromium driven by Playwright with every request recorded."""

from __future__ import annotations

from pathlib import Path
from urllib.parse import urlsplit

import pytest
from server_testkit import WorkerProcess, fused_once_per_run

from backend.settings import load_settings

REPO = Path(__file__).resolve().parents[2]
OUTPUT = REPO / "test-output" / "frontend"


@pytest.fixture
def settings(data_dir):
    return load_settings(data_dir, lease_s=5.0)


@pytest.fixture
def worker(data_dir):
    w = WorkerProcess(data_dir, keep_output=False)
    yield w
    w.stop()


@pytest.fixture(scope="session")
def storage_box_fused(tmp_path_factory):
    """The simulator's storage box (frontend_testkit.storage_box_image) uploaded through the API
    and fused by a real `mrec worker`, once a run (server_testkit.fused_once_per_run: one build
    for all xdist workers). A module's `site` runs its own server on a copy
    (`frontend_testkit.fused_site`), so the tests that write (an upload, a review, a board's
    settings) change only their module's copy."""
    from frontend_testkit import fuse_through_worker, storage_box_image

    return fused_once_per_run(
        tmp_path_factory,
        "storage-box-fused",
        lambda data_dir: fuse_through_worker(data_dir, storage_box_image(), "storage-box.bin"),
    )


@pytest.fixture(scope="session")
def car_dump_fused(dump_image, tmp_path_factory):
    """The car figure-eight (`dump_image`) uploaded through the API and fused by a real
    `mrec worker`, once a run (one build for all xdist workers), for the modules that read its
    recording (test_viewer_idle, test_hostile_pages, test_board_page, test_firefox: each on its
    own copy through `fused_site`); the dashboard tests that test the upload itself upload it
    through the page."""
    from frontend_testkit import fuse_through_worker

    return fused_once_per_run(
        tmp_path_factory, "car-dump-fused", lambda data_dir: fuse_through_worker(data_dir, dump_image, "board-4242.bin")
    )


@pytest.fixture(scope="session")
def dump_image() -> bytes:
    """A small simulated dump: the simulator's car figure-eight when it is there."""
    from frontend_testkit import simulated_dump

    return simulated_dump()


class RecordedPage:
    """A page whose every request (and page error) is kept, to prove the page stays on 127.0.0.1."""

    def __init__(self, context):
        self.context = context
        self.requests: list[str] = []
        self.errors: list[str] = []
        self.pending: set = set()  # the page's fetch/XHR requests not answered yet
        context.on("request", self._sent)
        context.on("requestfinished", self.pending.discard)
        context.on("requestfailed", self.pending.discard)
        self.page = context.new_page()
        # a safety net, not a timing assertion: screenshots of a page with software WebGL in
        # its 3D view wait for a frame from 2 busy cores
        self.page.set_default_timeout(180_000)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))

    def _sent(self, request) -> None:
        self.requests.append(request.url)
        if request.resource_type in ("fetch", "xhr"):
            self.pending.add(request)

    def wait_requests_answered(self, quiet_s: float = 0.5, guard_s: float = 180.0) -> None:
        """Until every fetch/XHR the page sent is answered and none follows for quiet_s. Unlike
        Playwright's "networkidle" it ignores the 3D view's WebSocket and the page's event
        streams, which stay open; a guard against hangs, not a clock test."""
        quiet = waited = 0.0
        while quiet < quiet_s:
            assert waited < guard_s, f"requests still out after {guard_s:g} s: {[r.url for r in self.pending]}"
            self.page.wait_for_timeout(100)
            waited += 0.1
            quiet = quiet + 0.1 if not self.pending else 0.0

    def outside_requests(self) -> list[str]:
        bad = []
        for url in self.requests:
            parts = urlsplit(url)
            if parts.scheme in ("data", "blob", "about"):
                continue
            if parts.hostname != "127.0.0.1":
                bad.append(url)
        return bad


@pytest.fixture
def make_page(browser, request):
    """A recorded page signed in as the test server's admin (the test's `server`, or its module's
    `site["server"]`); signed_in=False: a page with no session."""
    contexts = []

    def make(width: int = 1280, height: int = 800, *, signed_in: bool = True) -> RecordedPage:
        ctx = browser.new_context(viewport={"width": width, "height": height})
        names = request.fixturenames
        server = (
            request.getfixturevalue("server")
            if "server" in names
            else request.getfixturevalue("site")["server"]
            if "site" in names
            else None
        )
        if signed_in and server is not None:
            ctx.add_cookies(server.browser_cookies())
        contexts.append(ctx)
        return RecordedPage(ctx)

    yield make
    for ctx in contexts:
        ctx.close()


@pytest.fixture(scope="session")
def output_dir() -> Path:
    OUTPUT.mkdir(parents=True, exist_ok=True)
    return OUTPUT
