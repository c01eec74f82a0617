"""A pytest plugin (loaded by tests/conftest.py): the run fails if a test leaves a child
process alive. After each test the process tree is compared with the one before it, so a
leftover is named with the test that started it; at the end of the session, once every
fixture is torn down, any descendant still alive is killed and the run fails (exit 1).

Reads /proc (Linux) rather than depend on psutil; zombies (exited, not yet reaped) are
not alive and do not count."""

from __future__ import annotations

import os
import signal
import time

import pytest

EXIT_GRACE_S = 30.0  # a stopped process may still be on its way out; this only bounds the wait

_started_by: dict[int, tuple[str, str]] = {}  # pid -> (test that started it, its command line)


def descendants(root: int | None = None) -> dict[int, str]:
    """pid -> command line of every live descendant of `root` (this process by default)."""
    root = os.getpid() if root is None else root
    parents: dict[int, list[int]] = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat", "rb") as f:
                stat = f.read().decode(errors="replace")
        except OSError:
            continue
        state, ppid = stat[stat.rindex(")") + 2 :].split()[:2]
        if state in ("Z", "X"):
            continue
        parents.setdefault(int(ppid), []).append(int(name))
    found: dict[int, str] = {}
    todo = list(parents.get(root, []))
    while todo:
        pid = todo.pop()
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                found[pid] = f.read().replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:
            continue
        todo.extend(parents.get(pid, []))
    return found


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    before = set(descendants())
    yield
    for pid, cmd in descendants().items():
        if pid not in before:
            _started_by.setdefault(pid, (item.nodeid, cmd))


def _alive_after_grace() -> dict[int, str]:
    deadline = time.monotonic() + EXIT_GRACE_S
    while True:
        left = descendants()
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.2)


def pytest_sessionfinish(session, exitstatus):
    if session.config.pluginmanager.hasplugin("dsession"):
        return  # pytest-xdist's controller: its children are the workers, each guarding its own tests
    left = _alive_after_grace()
    if not left:
        return
    lines = []
    for pid, cmd in left.items():
        test = _started_by.get(pid, ("collection or a session fixture", cmd))[0]
        lines.append(f"  pid {pid}, left by {test}: {cmd[:200]}")
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    message = "tests left processes running (killed now):\n" + "\n".join(lines)
    if reporter is not None:
        reporter.write_line(message, red=True)
    else:
        print(message)
    session.exitstatus = pytest.ExitCode.TESTS_FAILED
