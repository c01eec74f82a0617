"""The dashboard follows the server's schema: frontend/types/openapi.d.ts is what
openapi-typescript makes of a real server's /openapi.json (a difference fails), and tsc --checkJs
finds no path, method, parameter or field in frontend/js that the schema does not have. The last
test shows the check failing on exactly such a use."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import api_types
import pytest

REPO = Path(__file__).resolve().parents[2]
FRONTEND = REPO / "frontend"

pytestmark = pytest.mark.skipif(api_types.missing_tools() is not None, reason=str(api_types.missing_tools()))


def test_generated_types_are_the_servers_schema(server, client):
    schema = client.get("/openapi.json").json()
    assert api_types.generate(schema) == api_types.TYPES.read_text(), (
        "frontend/types/openapi.d.ts is not the running server's schema: run `make api-types`, "
        "then fix what tsc reports in frontend/js"
    )


@pytest.fixture(scope="module")
def one_tsc_run(tmp_path_factory):
    """One tsc program over the dashboard and over a copy of it with one unknown path and one
    unknown field (a tsc run is 15-35 s of CPU, so both checks share it). The files are ES
    modules, so the copy's declarations do not meet the dashboard's; each error line names its
    file, so every error is the copy's or the dashboard's."""
    broken = tmp_path_factory.mktemp("broken-copy")
    copy = broken / "frontend"
    shutil.copytree(FRONTEND, copy)
    api = copy / "js" / "api.js"
    text = api.read_text()
    api.write_text(text + '\nexport const nope = () => ok(client.GET("/api/no-such-path", {}));\n')
    path_line = text.count("\n") + 2
    fleet = copy / "js" / "fleet.js"
    text = fleet.read_text()
    fleet.write_text(text + "\n/** @param {Recording} r */\nexport const nope = (r) => r.start_utc_seconds;\n")
    field_line = text.count("\n") + 3
    config = json.loads(api_types.TSCONFIG.read_text())
    # The dashboard's own include (its js and types, globals.d.ts once) and the copy's ES
    # modules; a classic script's (api-docs.js) top-level names are global, so a second copy
    # of one would clash with the dashboard's: the copy's scripts stay out.
    copy_scripts = [f for f in (copy / "js").rglob("*.js") if not re.search(r"^(import|export) ", f.read_text(), re.M)]
    config["include"] = [
        str(FRONTEND / "js" / "**" / "*.js"),
        str(FRONTEND / "types" / "*.d.ts"),
        str(copy / "js" / "**" / "*.js"),
        str(copy / "types" / "openapi.d.ts"),
    ]
    config["exclude"] = [str(f) for f in copy_scripts]
    config["compilerOptions"]["paths"] = {
        "openapi-typescript-helpers": [str(api_types.NODE_MODULES / "openapi-typescript-helpers")]
    }
    tsconfig = broken / "tsconfig.json"
    tsconfig.write_text(json.dumps(config))
    run = api_types.typecheck(tsconfig, cwd=broken)
    errors = [line for line in run.stdout.splitlines() if "error TS" in line]
    in_copy = [e for e in errors if (broken / e.split("(", 1)[0]).resolve().is_relative_to(copy)]
    return {
        "run": run,
        "errors_in_copy": in_copy,
        "other_errors": [e for e in errors if e not in in_copy],
        "path_line": path_line,
        "field_line": field_line,
    }


def test_the_dashboard_uses_only_what_the_schema_has(one_tsc_run):
    run = one_tsc_run["run"]
    # no error outside the broken copy (a config error names no file: it lands here too)
    assert one_tsc_run["other_errors"] == [], run.stdout[-4000:] + run.stderr[-2000:]
    assert run.stderr.strip() == "", run.stderr[-2000:]


def test_the_check_fails_on_a_path_or_a_field_the_schema_lacks(one_tsc_run):
    """A copy of the dashboard with one unknown path and one unknown field: tsc names both."""
    run, errors = one_tsc_run["run"], one_tsc_run["errors_in_copy"]
    assert run.returncode != 0
    assert any(f"js/api.js({one_tsc_run['path_line']}," in e for e in errors), run.stdout
    assert any(f"js/fleet.js({one_tsc_run['field_line']}," in e and "start_utc_seconds" in e for e in errors), (
        run.stdout
    )
    assert len(errors) == 2, run.stdout


def test_the_vendored_client_is_the_npm_package():
    package = api_types.NODE_MODULES / "openapi-fetch"
    vendored = FRONTEND / "vendor" / "openapi-fetch"
    assert (vendored / "index.js").read_bytes() == (package / "dist" / "index.mjs").read_bytes()
    assert (vendored / "index.d.ts").read_bytes() == (package / "dist" / "index.d.mts").read_bytes()
    version = json.loads((vendored / "package.json").read_text())["version"]
    assert version == json.loads((package / "package.json").read_text())["version"]
