"""Algorithm 1's steps are found by file name in mapping/filter/, and nothing is left at the modules' old flat paths
(no compatibility shim, no import or path naming them)."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

#: Step of Algorithm 1 (ICRA 2014) → its module in mapping/filter/ and the phrase its docstring opens with.
STEPS = {
    "1": ("proposal", "Step 1 of Algorithm 1"),
    "1a": ("regions", "Step 1a of Algorithm 1"),
    "1b (proposals)": ("edges", "Step 1b of Algorithm 1"),
    "1b (verification)": ("closures", "Step 1b of Algorithm 1"),
    "1c": ("merge", "Step 1c of Algorithm 1"),
    "2": ("metric", "Step 2 of Algorithm 1"),
    "4": ("weights", "Step 4 of Algorithm 1"),
}

#: The flat modules of mapping/ that moved into mapping/filter/.
MOVED = (
    "particle", "topology", "pose_graph", "pose_graph_objective", "nodes", "closure_verification", "place_recognition",
    "shared_evidence", "scan_matching", "correlative_kernel", "match_workers", "laser_overlap", "covisibility",
    "region_bisection", "region_edges", "particle_weights",
)  # fmt: skip
SEARCHED = ("mapping", "server", "benchmarks", "tests", "docs", "scripts")
_OLD = "(" + "|".join(MOVED) + ")"
#: ``mapping.<old>``, ``mapping/<old>``, ``from mapping import <old>`` (also inside strings: a child's script).
OLD_NAME = re.compile(r"(?<![\w./])mapping[./]" + _OLD + r"\b|\bfrom mapping import (?:\w+(?: as \w+)?, )*" + _OLD + r"\b")


@pytest.mark.parametrize("step", STEPS)
def test_each_step_has_its_module(step: str) -> None:
    name, opening = STEPS[step]
    module = importlib.import_module(f"mapping.filter.{name}")
    assert (module.__doc__ or "").startswith(opening), f"mapping/filter/{name}.py: its docstring names another step"


@pytest.mark.parametrize("old", MOVED)
def test_nothing_is_left_at_the_old_path(old: str) -> None:
    # The file, not importlib.util.find_spec: an editable install of another checkout would answer for it.
    assert not (REPO / "mapping" / f"{old}.py").exists(), f"mapping/{old}.py is back"


def test_no_file_names_an_old_path() -> None:
    this = Path(__file__).resolve()
    found = []
    for top in SEARCHED:
        for path in sorted((REPO / top).rglob("*")):
            if path.suffix not in {".py", ".md", ".sh", ".toml"} or path.resolve() == this or "__pycache__" in path.parts:
                continue
            for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
                found += [f"{path.relative_to(REPO)}:{n}: {m.group(0)}" for m in OLD_NAME.finditer(line)]
    assert found == [], "old module paths (now mapping/filter/...):\n" + "\n".join(found)
