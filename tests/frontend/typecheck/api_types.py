"""The dashboard's TypeScript view of the API: frontend/types/openapi.d.ts, generated from the
server's OpenAPI schema by openapi-typescript (npm, installed here by `make browser`).

    .venv/bin/python tests/frontend/typecheck/api_types.py      # or: make api-types

rewrites the file from the schema of `create_app`; tests/frontend/test_api_contract.py
regenerates it from a running server's /openapi.json and fails on any difference, then runs
tsc --checkJs over frontend/js against it."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[2]
TYPES = REPO / "frontend" / "types" / "openapi.d.ts"
NODE_MODULES = HERE / "node_modules"
OPENAPI_TS = NODE_MODULES / "openapi-typescript" / "bin" / "cli.js"
TSC = NODE_MODULES / "typescript" / "bin" / "tsc"
TSCONFIG = HERE / "tsconfig.json"


def missing_tools() -> str | None:
    """Why the tools cannot run here, or None."""
    if shutil.which("node") is None:
        return "node is not installed"
    if not OPENAPI_TS.exists() or not TSC.exists():
        return f"npm packages missing in {HERE} (`make browser` runs npm ci there)"
    return None


def generate(schema: dict) -> str:
    """openapi-typescript's declarations for `schema`, as text."""
    with tempfile.TemporaryDirectory() as tmp:
        src, out = Path(tmp) / "openapi.json", Path(tmp) / "openapi.d.ts"
        src.write_text(json.dumps(schema, indent=1))
        run = subprocess.run(
            ["node", str(OPENAPI_TS), str(src), "-o", str(out)], capture_output=True, text=True, timeout=600
        )
        if run.returncode != 0:
            raise RuntimeError(f"openapi-typescript failed:\n{run.stdout}\n{run.stderr}")
        return out.read_text()


def typecheck(tsconfig: Path = TSCONFIG, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """tsc --noEmit --checkJs with `tsconfig` (the dashboard's, unless a test passes another);
    tsc names each error's file relative to `cwd`."""
    return subprocess.run(
        ["node", str(TSC), "-p", str(tsconfig), "--pretty", "false"],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=cwd,
    )


def app_schema() -> dict:
    """The OpenAPI schema of the app, built without serving it."""
    from backend.app import create_app
    from backend.settings import load_settings

    with tempfile.TemporaryDirectory() as tmp:
        return create_app(load_settings(Path(tmp) / "data")).openapi()


if __name__ == "__main__":
    why = missing_tools()
    if why:
        sys.exit(f"api_types: {why}")
    TYPES.write_text(generate(app_schema()))
    print(f"wrote {TYPES.relative_to(REPO)}")
