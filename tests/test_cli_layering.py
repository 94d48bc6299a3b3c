"""The ``semmap`` console script is the library's CLI: it imports no part of the server until ``serve`` runs."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Run in a fresh interpreter: import the console script's target as pyproject.toml names it, optionally run it
# with ARGS, then print the server/web-framework modules that ended up in sys.modules and what it printed.
PROBE = """
import contextlib, importlib, io, json, sys
target, args = sys.argv[1], sys.argv[2:]
module, func = target.split(":")
entry = getattr(importlib.import_module(module), func)
out = io.StringIO()
if args:
    sys.argv = ["semmap", *args]
    with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
        entry()
heavy = sorted(m for m in sys.modules if m.split(".")[0] in ("server", "fastapi", "starlette", "uvicorn"))
print(json.dumps({"modules": heavy, "stdout": out.getvalue()}))
"""


def _probe(*args: str) -> dict[str, object]:
    target = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]["semmap"]
    done = subprocess.run([sys.executable, "-c", PROBE, target, *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


def test_console_script_is_the_library_cli() -> None:
    target = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]["semmap"]
    assert target.split(":")[0].startswith("mapping.cli"), target


def test_importing_the_cli_imports_no_server() -> None:
    assert _probe()["modules"] == []


def test_help_lists_serve_without_importing_the_server() -> None:
    probe = _probe("--help")
    assert probe["modules"] == []
    commands = str(probe["stdout"])
    for name in ("serve", "demo", "map", "communities"):
        assert f" {name} " in commands, commands
    probe = _probe("serve", "--help")
    assert probe["modules"] == [] and "--port" in str(probe["stdout"]), probe
