"""`mrec`: one command line for the whole system.

Each module in backend/commands/ adds its own commands through `register(app)`, so that
the modules stay one job each. Exit codes (backend/exits.py) are documented in docs/cli.md.
"""

from __future__ import annotations

import importlib
import pkgutil

import typer

from backend import commands
from backend.exits import EXIT_BAD_INPUT, EXIT_DENIED, EXIT_IO, EXIT_NOT_FOUND, EXIT_OK, EXIT_USAGE, EXIT_VERDICT, fail  # noqa: F401  (the codes, for scripts and tests that import them from here)

app = typer.Typer(no_args_is_help=True, add_completion=False, help="mrec: MEMS motion recorder fleet dashboard.")


def _register_commands() -> None:
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):  # a helper of a command (backend/commands/_remote.py), no command itself
            continue
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(app)


_register_commands()


def main() -> None:
    app()
