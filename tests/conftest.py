"""Shared fixtures: where the real public data lives, and temporary tours."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

# Hypothesis' per-example deadline is a timing assert; on a shared 2-core machine it fails at random.
# Under CI the examples are derandomised, so a run's verdict depends on the code, not on the draw;
# local runs keep exploring new examples.
settings.register_profile("semmap", deadline=None)
settings.register_profile("ci", deadline=None, derandomize=True)
settings.load_profile("ci" if os.environ.get("CI") else "semmap")

REPO = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path | None:
    """``$SEMMAP_DATA`` or ``../shared/data`` beside the checkout, if it exists."""
    env = os.environ.get("SEMMAP_DATA")
    candidates = [Path(env)] if env else []
    candidates.append(REPO.parent / "shared" / "data")
    for c in candidates:
        if c.is_dir():
            return c
    return None


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The real data folder; tests using it are skipped with a reason when it is absent."""
    d = shared_data_dir()
    if d is None:
        pytest.skip("real data not found: set SEMMAP_DATA or place shared/data beside the checkout")
    return d
