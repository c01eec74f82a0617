"""The layout holds: imports follow the data path (import-linter's contracts in pyproject.toml,
between the packages and inside backend/), and SQL is written in backend/store/ only."""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("ingest", "fusion", "transport", "simulator", "backend")
LINT = [
    sys.executable,
    "-c",
    "import sys; from importlinter.cli import lint_imports_command; sys.exit(lint_imports_command())",
    "--no-cache",
]
# a statement (a keyword and what it acts on) or a bare transaction word; the lone word "drop"
# is an event kind (transport: shock, drop, tilt), not SQL
SQL = re.compile(
    r"^\s*(?:(?:SELECT|INSERT|UPDATE|DELETE|CREATE|ALTER|DROP|PRAGMA)\s+\S|(?:BEGIN|COMMIT|ROLLBACK)\b)", re.I
)


def _lint(root: Path) -> subprocess.CompletedProcess:
    """lint-imports on the tree at `root` (its pyproject.toml), importing the packages from there."""
    env = dict(os.environ, PYTHONPATH=str(root))
    return subprocess.run(LINT, cwd=root, env=env, capture_output=True, text=True, timeout=600)


def test_imports_follow_the_data_path():
    r = _lint(REPO)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "4 kept, 0 broken" in r.stdout


def _copy(tmp_path: Path) -> Path:
    root = tmp_path / "tree"
    root.mkdir()
    shutil.copy(REPO / "pyproject.toml", root)
    for pkg in PACKAGES:
        shutil.copytree(REPO / pkg, root / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return root


def test_the_contracts_catch_imports_against_the_direction(tmp_path):
    """The same contracts on a copy of the tree with one wrong import each: every one is reported."""
    root = _copy(tmp_path)
    wrong = {
        "backend/store/boards.py": "import backend.usecases.boards",  # the store reaching up to a use case
        "backend/usecases/jobs.py": "import backend.api.jobs",  # a use case reaching the HTTP layer
        "backend/api/health.py": "import backend.commands.serve",  # a router reaching the CLI
        "backend/live/services.py": "import backend.api.viewer",  # the live path reaching a router
        "backend/api/dumps.py": "from backend.store import dumps",  # a router around the use cases
        "ingest/flash/parser.py": "import fusion.columns",  # ingest reaching up to fusion
        "fusion/columns.py": "import simulator",  # fusion and the simulator are independent
        "fusion/track.py": "import transport.trip",  # fusion reaching up to the transport review
        "transport/trip.py": "import simulator.events",  # detection reading the simulator's truth
    }
    for path, line in wrong.items():
        file = root / path
        file.write_text(file.read_text() + f"\n{line}  # wrong on purpose\n")
    r = _lint(root)
    assert r.returncode != 0
    for path, line in wrong.items():
        importer = path.removesuffix(".py").replace("/", ".")
        assert importer in r.stdout, (importer, r.stdout[-3000:])
    assert "0 kept, 4 broken" in r.stdout


def test_sql_is_written_in_the_store_only():
    """No SQL text and no execute()/query() call in backend/ outside backend/store/."""
    offences = []
    for path in sorted((REPO / "backend").rglob("*.py")):
        if "store" in path.relative_to(REPO / "backend").parts[:1]:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and SQL.match(node.value):
                offences.append(f"{path.relative_to(REPO)}:{node.lineno}: SQL text {node.value[:40]!r}")
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr in ("execute", "executescript", "executemany", "query")
            ):
                offences.append(f"{path.relative_to(REPO)}:{node.lineno}: .{node.func.attr}()")
    assert not offences, "\n".join(offences)
