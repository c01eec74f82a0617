"""Suite-wide settings: hypothesis profiles (HYPOTHESIS_PROFILE=ci in CI, dev by default); one
Chromium for the browser tests; the app on a real server (server_testkit) for the service,
dashboard and live tests, each of which brings its own `settings` fixture."""

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("ci", max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("fuzz", max_examples=20_000, deadline=None, suppress_health_check=list(HealthCheck))
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))


# process_guard: the run fails if a test leaves a child process alive; xdist_schedule: how
# `make test` spreads the tests over its pytest-xdist workers
pytest_plugins = ["process_guard", "xdist_schedule"]


# One Chromium for the whole run: Playwright's sync API allows a single running instance per
# thread, so every browser test (dashboard, live page) shares this session fixture.
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-default-apps",
    "--disable-sync",
    "--no-first-run",
    "--disable-features=Translate,OptimizationHints,MediaRouter",
]


@pytest.fixture(scope="session")
def browser():
    """Debian's Chromium, headless, through Playwright (no browser download)."""
    if not Path(CHROMIUM).exists():
        pytest.skip(f"{CHROMIUM} is not installed (Debian package chromium; `make test` installs it)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def data_dir(tmp_path) -> Path:
    d = tmp_path / "data"
    d.mkdir()
    return d


@pytest.fixture
def server(settings):
    """create_app(settings) on a real uvicorn server on 127.0.0.1, in this process."""
    from server_testkit import ServerThread

    with ServerThread(settings) as srv:
        yield srv


@pytest.fixture
def client(server):
    with server.client() as c:  # signed in as an admin of fleet 1 (server_testkit.ServerThread)
        yield c
