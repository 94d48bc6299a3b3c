"""Result files that say what made them: the command, the commit and the date.

Every benchmark writes its results through :func:`write_results`: a JSON payload gains a ``provenance``
object (``{"command", "commit", "date"}``) as its first key, a markdown table a header line under its title.
A list payload is kept under ``"results"`` beside it, so every JSON result file is an object.
"""

from __future__ import annotations

import datetime as dt
import functools
import json
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"


@functools.cache
def _commit() -> str:
    """The checkout's short commit, ``-dirty`` when tracked files differ from it; "unrecorded" outside git.

    Asked once per process: a run that writes its ``.json`` and then its ``.md`` stamps both with the state it
    started from (the first write would otherwise make the second ``-dirty``)."""
    try:
        out = subprocess.run(["git", "-C", str(REPO), "describe", "--always", "--dirty", "--abbrev=10"],
                             capture_output=True, text=True, timeout=30, check=True)
    except (OSError, subprocess.SubprocessError):
        return "unrecorded"
    return out.stdout.strip() or "unrecorded"


def command(argv: list[str]) -> str:
    """``python -m benchmarks.<area>.<name> ARGS`` for ``argv`` (``sys.argv`` of a script run either way)."""
    script = Path(argv[0]).resolve() if argv else Path()
    try:
        module = ".".join(script.relative_to(REPO).with_suffix("").parts)
    except ValueError:
        module = argv[0] if argv else "?"
    return shlex.join(["python", "-m", module, *argv[1:]])


def provenance(argv: list[str]) -> dict[str, str]:
    """``{"command", "commit", "date"}`` of this run (date in UTC, to the second)."""
    now = dt.datetime.now(dt.timezone.utc).replace(microsecond=0).isoformat()
    return {"command": command(argv), "commit": _commit(), "date": now}


def stamp_markdown(text: str, prov: dict[str, str]) -> str:
    """``text`` with a provenance line under its first ``# `` title (or on top when it has none)."""
    line = f"_Made by `{prov['command']}` at commit `{prov['commit']}` on {prov['date']}._"
    lines = text.splitlines()
    at = 1 if lines and lines[0].startswith("# ") else 0
    rest = lines[at:]
    while rest and not rest[0].strip():
        rest = rest[1:]
    return "\n".join([*lines[:at], *([""] if at else []), line, "", *rest]).rstrip("\n") + "\n"


def write_results(path: Path, payload: Any, argv: list[str] | None = None, *, indent: int = 1) -> Path:
    """Write ``payload`` to ``path`` with its provenance: JSON for ``.json`` (any JSON-able value; numpy
    scalars become floats), markdown text for ``.md``. ``argv`` defaults to ``sys.argv``. Returns ``path``."""
    prov = provenance(sys.argv if argv is None else argv)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".json":
        body = {"provenance": prov, **payload} if isinstance(payload, dict) else {"provenance": prov, "results": payload}
        path.write_text(json.dumps(body, indent=indent, default=float) + "\n")
    elif path.suffix == ".md":
        path.write_text(stamp_markdown(str(payload), prov))
    else:
        raise ValueError(f"{path}: results are .json or .md")
    return path


def read_results(path: Path) -> Any:
    """A result file's payload without its provenance (the list for list payloads); old files unchanged."""
    doc = json.loads(Path(path).read_text())
    if isinstance(doc, dict) and "provenance" in doc:
        rest = {k: v for k, v in doc.items() if k != "provenance"}
        return rest["results"] if set(rest) == {"results"} else rest
    return doc
