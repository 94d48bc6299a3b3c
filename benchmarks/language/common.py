"""Shared helpers of the language benchmarks and fitters: simulated tours, observed mapping runs and the clause
being grounded."""

from __future__ import annotations

import subprocess
from collections import Counter
from pathlib import Path
from typing import Protocol

import numpy as np

from mapping.config import SemmapConfig
from mapping.io.sources import open_events
from mapping.odometry_delay import with_estimated_delay
from mapping.pipeline import input_files
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantic_map import input_digest
from mapping.trace import MapperEvent

ROOT = Path(__file__).resolve().parents[2]


def simulated_tour(folder: Path, seed: int) -> Path:
    """``folder/tour{seed}``, simulated with ``semmap simulate`` unless it is already there."""
    tour = folder / f"tour{seed}"
    if not (tour / "tour.jsonl").exists():
        subprocess.run([str(ROOT / ".venv/bin/semmap"), "simulate", "--seed", str(seed), "--out", str(tour)],
                       check=True, capture_output=True)  # fmt: skip
    return tour


class MapperWatcher(Protocol):
    """A mapper observer that reads the mapper it watches (``mapper`` is set before the first event)."""

    mapper: SemanticGraphMapper | None

    def __call__(self, event: MapperEvent) -> None: ...


def observed_map(tour: Path, config: SemmapConfig, watcher: MapperWatcher) -> tuple[SemanticGraphMapper, str]:
    """``mapping.pipeline.map_path(tour, config=config)`` with ``watcher`` observing the mapper
    (``nodes.odometry_delay_auto`` resolved first, as ``map_path`` does)."""
    config = with_estimated_delay(config, open_events(tour))
    mapper = SemanticGraphMapper(config, observers=[watcher])
    watcher.mapper = mapper
    for event in open_events(tour):
        mapper.push(event)
    mapper.finish()
    return mapper, input_digest(input_files(tour))


def allocentric_truth(state: dict, lines: list[dict]) -> dict | None:
    """The narration-truth line of the utterance ``state`` says is being grounded (keys ``mapper``, ``key``), when
    the mapper is known and that utterance is allocentric; else None."""
    key = state["key"]
    if state["mapper"] is None or key is None or not key.startswith("utterance:"):
        return None
    line = lines[int(key.split(":")[1])]
    return line if line["kind"] == "allocentric" else None


def referent_holds(mapper, truth, p, regions: list[int], referent: object) -> list[bool]:  # type: ignore[no-untyped-def]
    """For each region of particle ``p``: whether the majority of its nodes lie in the true region ``referent``."""
    holds = []
    for r in regions:
        members = p.topology.members[r]
        holds.append(Counter(truth.at(mapper.nodes[i].t).region for i in members).most_common(1)[0][0] == referent)
    return holds


def referent_log_likelihood(phi, hold, nu: float, rho: float) -> float | None:  # type: ignore[no-untyped-def]
    """log P(the truth | one clause's referent scores ``phi``) under the grounding's referent prior
    π_f = ρ Φ_f / (Σ Φ + ν): the mass on the true referent(s) ``hold``, or when none of the candidates is the
    referent, 1 − Σ π ("not a mapped region"). None when no candidate scored."""
    phi = np.asarray(phi, dtype=float)
    hold = np.asarray(hold, dtype=bool)
    total = float(phi.sum())
    if total <= 0.0:
        return None
    p_true = rho * float(phi[hold].sum()) / (total + nu) if hold.any() else 1.0 - rho * total / (total + nu)
    return float(np.log(max(p_true, 1e-12)))
