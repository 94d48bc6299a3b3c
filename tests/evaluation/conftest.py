"""Synthetic tours with known truth, and maps built from them, for the evaluation tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from mapping.io.truth import Truth, TruthRecord, write_truth
from mapping.semantic_map import SCHEMA, SemanticMap

CATEGORIES = ("conference_room", "elevator_lobby", "hallway", "lab", "lounge", "office")

# Axis-aligned rooms (xmin, xmax, ymin, ymax): a hallway with two offices above it and a lab at its end.
ROOMS = {
    "H": ((0.0, 12.0, -1.0, 1.0), "hallway"),
    "O1": ((1.0, 4.0, 1.0, 4.0), "office"),
    "O2": ((6.0, 9.0, 1.0, 4.0), "office"),
    "L": ((12.0, 16.0, -3.0, 3.0), "lab"),
}
# Down the hall, into and out of each office, into the lab and back down the hall (revisits).
WAYPOINTS = [
    (0.2, 0.0),
    (2.5, 0.0),
    (2.5, 3.2),
    (2.5, 0.0),
    (7.5, 0.0),
    (7.5, 3.2),
    (7.5, 0.0),
    (14.0, 0.0),
    (14.0, 2.0),
    (14.0, 0.0),
    (0.2, 0.0),
]


def region_at(x: float, y: float) -> str:
    # Offices first: their floor edge y = 1 belongs to the room (a doorway pose belongs to the room).
    for name in ("O1", "O2", "L", "H"):
        (x0, x1, y0, y1), _ = ROOMS[name]
        if x0 <= x <= x1 and y0 <= y <= y1:
            return name
    raise ValueError(f"({x}, {y}) is in no room")


def tour_truth(step: float = 0.3, dt: float = 0.25, t0: float = 100.0) -> Truth:
    """Truth records every ``step`` m along the waypoints, ``dt`` s apart, heading along the path."""
    recs = []
    t = t0
    for (ax, ay), (bx, by) in zip(WAYPOINTS, WAYPOINTS[1:], strict=False):
        seg = np.hypot(bx - ax, by - ay)
        th = float(np.arctan2(by - ay, bx - ax))
        for s in np.arange(0.0, seg, step):
            x, y = ax + (bx - ax) * s / seg, ay + (by - ay) * s / seg
            g = region_at(x, y)
            recs.append(TruthRecord(t=t, x=x, y=y, theta=th, region=g, category=ROOMS[g][1]))
            t += dt
    return Truth(recs)


def node_records(truth: Truth, spacing: float = 1.0) -> list[TruthRecord]:
    """The paper's node rule on true poses: the first record after ``spacing`` m of travel since the last node."""
    out = [truth.records[0]]
    travelled = 0.0
    for a, b in zip(truth.records, truth.records[1:], strict=False):
        travelled += float(np.hypot(b.x - a.x, b.y - a.y))
        if travelled >= spacing:
            out.append(b)
            travelled = 0.0
    return out


def one_hot(category: str) -> dict[str, float]:
    return {c: (1.0 if c == category else 0.0) for c in CATEGORIES}


def build_map(
    nodes: list[TruthRecord],
    assignment: list[int],
    categories: dict[int, dict[str, float]],
    edges: list[tuple[int, int]],
) -> SemanticMap:
    """A valid map document from node truth records, a region per node, region distributions and edges."""
    regions = sorted(set(assignment))
    doc = {
        "schema": SCHEMA,
        "frame": "odom at the first node",
        "provenance": {"version": "test", "seed": 0, "particles": 1, "config": {}, "input": "sha256:" + "0" * 64},
        "nodes": [
            {"id": i, "t": r.t, "pose": [r.x, r.y, r.theta], "region": a}
            for i, (r, a) in enumerate(zip(nodes, assignment, strict=False))
        ],
        "regions": [
            {
                "id": g,
                "nodes": [i for i, a in enumerate(assignment) if a == g],
                "category": categories[g],
                "labels": {"unknown": 1.0},
            }
            for g in regions
        ],
        "region_edges": sorted({(min(a, b), max(a, b)) for a, b in edges if a != b}),
        "particles": [{"id": 0, "weight": 1.0, "log_weight": -1.0, "regions": len(regions)}],
    }
    return SemanticMap.model_validate(doc)


def oracle_map(truth: Truth) -> SemanticMap:
    """Regions = true regions, edges = the tour's true adjacency, one-hot true categories."""
    from mapping.evaluation.node_truth import truth_region_edges

    nodes = node_records(truth)
    names = sorted({r.region for r in nodes})
    ids = {g: k for k, g in enumerate(names)}
    cats = {ids[g]: one_hot(ROOMS[g][1]) for g in names}
    edges = [(ids[a], ids[b]) for a, b in truth_region_edges(truth) if a in ids and b in ids]
    return build_map(nodes, [ids[r.region] for r in nodes], cats, edges)


@pytest.fixture
def truth() -> Truth:
    return tour_truth()


@pytest.fixture
def tour_dir(tmp_path: Path, truth: Truth) -> Path:
    d = tmp_path / "tour"
    d.mkdir()
    write_truth(d / "truth.jsonl", truth.records)
    (d / "tour.jsonl").write_text("")
    return d


@pytest.fixture
def make_map() -> Callable[..., SemanticMap]:
    return build_map


@pytest.fixture
def make_oracle() -> Callable[[Truth], SemanticMap]:
    return oracle_map


@pytest.fixture
def nodes_of() -> Callable[[Truth], list[TruthRecord]]:
    return node_records
