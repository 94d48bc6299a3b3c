"""Fit the region extent cue P(s_r | C_r) (``mapping/data/region_extent_cue.json``, ``semantics.region_extent_cue``).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.fit_region_extent_cue [--out mapping/data/region_extent_cue.json]

The training floors are the semantic model's own, generated floors 200-205 (``fit_semantic_model.py``): none of
the scored buildings (the ipa plans of the varied test bed, the real Freiburg logs), so every figure scored with the
shipped table is held out of its fit. One simulated tour per floor (``SimulationConfig()`` defaults, rng seed =
floor seed); a node every 1 m of true travel (``nodes.spacing``), at the first scan past it, as the mapper places
them; each true room's s_r is the bin of the median scan extent of its nodes
(:func:`mapping.semantics.region_extent.scan_extent`, clipped at ``--clip`` m), and P(bin | C) = (rooms of C in the
bin + 1) / (rooms of C + bins), add-one as ``fitted_category_prior``. The bin edges (``--edges``, m²) are set by
hand around the spread the floors show (offices 9-22 m², labs and lounges 17-32, docs/semantic-layer.md), not fitted.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from mapping.config import NodeConfig, SimulationConfig
from mapping.semantics import default_semantic_model
from mapping.semantics.region_extent import RegionExtentCue, scan_extent
from mapping.simulation import generated_floor, simulate_tour

REPO = Path(__file__).resolve().parents[2]
SEEDS = range(200, 206)
EDGES = (12.0, 16.0, 20.0, 26.0)


def room_extents(tour, clip: float, spacing: float) -> dict[str, tuple[str, list[float]]]:  # type: ignore[no-untyped-def]
    """True room → (its category, the scan extents of the nodes placed in it: one per ``spacing`` m of travel)."""
    scans = [e for e in tour.events if e.type == "scan"]
    xy = np.array([[r.x, r.y] for r in tour.truth])
    travel = np.r_[0.0, np.cumsum(np.hypot(*np.diff(xy, axis=0).T))]
    out: dict[str, tuple[str, list[float]]] = {}
    due = 0.0
    for scan, rec, d in zip(scans, tour.truth, travel):
        if d >= due:
            out.setdefault(rec.region, (rec.category, []))[1].append(
                scan_extent(scan.ranges, scan.angle_increment, scan.range_min, clip))
            due = d + spacing
    return out


def fit(edges: tuple[float, ...], clip: float) -> tuple[RegionExtentCue, dict[str, list[float]]]:
    """The cue table from the training floors, and every room's median extent by category."""
    cats = default_semantic_model().category_names
    medians: dict[str, list[float]] = defaultdict(list)
    for s in SEEDS:
        tour = simulate_tour(generated_floor(seed=s), config=SimulationConfig(), rng=np.random.default_rng(s))
        for cat, ext in room_extents(tour, clip, NodeConfig().spacing).values():
            medians[cat].append(float(np.median(ext)))
    table = {}
    for c in cats:
        counts = np.bincount(np.searchsorted(np.asarray(edges), medians.get(c, []), side="right"),
                             minlength=len(edges) + 1) + 1.0
        table[c] = [round(float(v), 6) for v in counts / counts.sum()]
    for c, row in table.items():  # rounding: make each row sum to 1 exactly on its last entry
        row[-1] = round(1.0 - sum(row[:-1]), 6)
    cue = RegionExtentCue.model_validate({
        "clip": clip, "edges": list(edges), "table": table,
        "provenance": {"command": "python -m benchmarks.mapping.fit_region_extent_cue " + " ".join(sys.argv[1:]),
                       "floors": f"generated floors {SEEDS.start}-{SEEDS.stop - 1}, one tour each",
                       "rooms": {c: len(v) for c, v in sorted(medians.items())}}})
    return cue, medians


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(REPO / "mapping" / "data" / "region_extent_cue.json"))
    ap.add_argument("--clip", type=float, default=8.0)
    ap.add_argument("--edges", default=",".join(str(e) for e in EDGES))
    a = ap.parse_args()
    cue, medians = fit(tuple(float(x) for x in a.edges.split(",")), a.clip)
    for c, v in sorted(medians.items()):
        print(f"{c:16s} rooms {len(v):3d}  median extent {np.median(v):5.1f} m²  P(bin | C) {cue.table[c]}")
    Path(a.out).write_text(json.dumps(cue.model_dump(by_alias=True), indent=1) + "\n")
    print(f"-> {a.out}")


if __name__ == "__main__":
    main()
