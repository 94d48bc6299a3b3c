"""Leave-one-building-out choice of ``regions.visibility_narrowing`` and ``visibility_narrowing_aperture``.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.narrowing_fit [--buildings A,B,...] [--seed 0] [--out PATH]

On each building's ``baseline`` tour of ``benchmarks.mapping.varied_tours`` (at the true poses, a node per
``nodes.spacing`` of travel, node pairs at most 15 m apart) the node pairs the default co-visibility
(``mapping.filter.covisibility``, aperture ``regions.visibility_aperture``) joins are counted by whether the option
would remove them: every node of the pair that sees the other does so through an opening narrower than the
aperture candidate while its own lateral clearance (``mapping.filter.doorways.lateral_clearance`` of its scan) is at
least the ratio candidate times the opening. Counted within one true room (``same``: a loss) and across two rooms
(``cross``: what the option is for). For each held-out building the candidate with the largest ``cross − same``
summed over the other buildings is its leave-one-building-out choice; ``all`` is the choice over every building
(for tours of other buildings, e.g. the real Freiburg logs). Writes ``benchmarks/results/narrowing_fit.{json,md}``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.mapping.varied_tours import variant_tour
from benchmarks.provenance import write_results
from mapping.config import SemmapConfig
from mapping.filter.covisibility import NodeView
from mapping.filter.doorways import lateral_clearance
from mapping.geometry import relative_xy

APERTURES = (1.6, 1.8, 2.0, 2.5, 3.0)
RATIOS = (2.0, 2.5, 3.0)
BUILDINGS = "lab_b_scan,office_b,office_f,lab_f_scan,office_c,office_g"


def counts(building: str, seed: int) -> dict[str, Any]:
    """Per candidate ``"aperture/ratio"``: the same-room and cross-room co-visible pairs the option removes."""
    tour = variant_tour("baseline", building, seed)
    cfg = SemmapConfig()
    reg = cfg.regions
    scans = [e for e in tour.events if e.type == "scan"]
    poses = tour.trajectory.at([e.t for e in scans])
    room = [r.region for r in tour.truth]
    nodes: list[int] = []
    for k, p in enumerate(poses):
        if not nodes or math.hypot(*(p[:2] - poses[nodes[-1]][:2])) >= cfg.nodes.spacing:
            nodes.append(k)
    views = [NodeView(scans[k], open_range=reg.visibility_open_range) for k in nodes]
    clear = []
    for k in nodes:
        e = scans[k]
        rng = np.asarray(e.ranges, dtype=float)
        bear = e.angle_min + e.angle_increment * np.arange(len(rng))
        ok = np.isfinite(rng) & (rng >= e.range_min) & (rng < e.range_max)
        lx, ly, lt = e.laser_pose
        pts = np.c_[lx + rng[ok] * np.cos(bear[ok] + lt), ly + rng[ok] * np.sin(bear[ok] + lt)]
        clear.append(lateral_clearance(pts, lx, slab=cfg.doorways.slab))
    out = {f"{a}/{q}": {"same": 0, "cross": 0} for a in APERTURES for q in RATIOS}
    pairs = {"same": 0, "cross": 0}
    for i in range(len(nodes)):
        for j in range(i + 1, len(nodes)):
            pi, pj = poses[nodes[i]], poses[nodes[j]]
            if math.hypot(*(pi[:2] - pj[:2])) > 15.0:
                continue
            m = reg.visibility_margin
            widths = ((views[i].opening(relative_xy(pi, pj), margin=m), clear[i]),
                      (views[j].opening(relative_xy(pj, pi), margin=m), clear[j]))
            seen = [(w, c) for w, c in widths if w is not None and w >= reg.visibility_aperture]
            if not seen:
                continue  # not co-visible at the defaults
            kind = "same" if room[nodes[i]] == room[nodes[j]] else "cross"
            pairs[kind] += 1
            for a in APERTURES:
                for q in RATIOS:
                    if all(w < a and c >= q * w for w, c in seen):
                        out[f"{a}/{q}"][kind] += 1
    return {"building": building, "seed": seed, "nodes": len(nodes), "covisible_pairs": pairs, "removed": out}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--buildings", default=BUILDINGS)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="benchmarks/results/narrowing_fit")
    args = ap.parse_args()
    rows = [counts(b, args.seed) for b in args.buildings.split(",")]
    for r in rows:
        print(r["building"], r["covisible_pairs"], flush=True)
    keys = list(rows[0]["removed"])

    def choice(held: str | None) -> dict[str, Any]:
        net = {k: sum(r["removed"][k]["cross"] - r["removed"][k]["same"] for r in rows if r["building"] != held)
               for k in keys}
        best = max(keys, key=lambda k: net[k])
        aperture, ratio = (float(v) for v in best.split("/"))
        return {"held_out": held or "all", "aperture": aperture, "ratio": ratio, "net": net[best]}

    fits = [choice(r["building"]) for r in rows] + [choice(None)]
    lines = [
        "# visibility_narrowing: leave-one-building-out choice (co-visible pairs removed at true poses)", "",
        f"Seed {args.seed}, `baseline` tours of the varied test bed. Removed pairs per candidate (aperture m / ratio): "
        "same room / across rooms.", "",
        "| building | co-visible pairs same / cross | " + " | ".join(keys) + " |",
        "|---|---|" + "---|" * len(keys),
    ]
    for r in rows:
        cells = " | ".join(f"{r['removed'][k]['same']} / {r['removed'][k]['cross']}" for k in keys)
        lines.append(f"| {r['building']} | {r['covisible_pairs']['same']} / {r['covisible_pairs']['cross']} | {cells} |")
    lines += ["", "| held out | aperture m | ratio | cross − same on the others |", "|---|---|---|---|"]
    lines += [f"| {f['held_out']} | {f['aperture']} | {f['ratio']} | {f['net']} |" for f in fits]
    out = Path(args.out)
    write_results(out.with_suffix(".json"), {"buildings": rows, "fits": fits})
    write_results(out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
