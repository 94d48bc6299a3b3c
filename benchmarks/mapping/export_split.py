"""The exported trajectory's scans between nodes, from the wheels or from the laser odometry
(``nodes.export_scan_odometry``, issue 18): one mapper run, the same node poses (the ML particle's), three ways of
placing each in-between scan in its node's frame, scored on the relations split by time gap and by scan kind.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.export_split --log fr079 --seed 0 --set nodes.scan_odometry=true \
        --set nodes.scan_odometry_reverse=true --set pose_graph.finish_local_radius=5 --out benchmarks/results/NAME

* ``wheels``: registered to the node's scan by ICP from the wheels' pose, the wheels' where it fails (the export
  with the option off);
* ``laser``: the laser odometry's pose alone (no registration);
* ``laser_icp``: registered from the laser odometry's pose, that pose where it fails (the option on).

Needs ``nodes.scan_odometry``. Split: gap < 1 s, 1-10 s, < 10 s, ≥ 10 s; scan kinds ``node-mid`` (one of the two
scans is a node's own), ``mid-mid``; ``same`` / ``across`` (the two scans hang from one node or two); and, for the
relations under 10 s, whether both scans registered from the wheels. Writes OUT.json and OUT.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from benchmarks.cli import overrides_needing_out
from benchmarks.mapping.remaining_split import errors
from benchmarks.mapping.slam_relations import LOGS, data_dir
from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemmapConfig
from mapping.evaluation.relations import read_relations
from mapping.geometry import compose
from mapping.io.tum import Trajectory
from mapping.pipeline import map_path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", required=True, choices=sorted(LOGS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--out", required=True)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE")
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=True)
    base = data_dir() / "carmen_slam_benchmark"
    rel = read_relations(base / "relations" / f"{args.log}.relations")
    cfg = SemmapConfig(particles=ParticleConfig(count=args.particles, seed=args.seed)).with_overrides(overrides)
    cfg = cfg.with_overrides({"nodes.export_scan_odometry": False})  # the store's guesses are the wheels'
    mapper, _ = map_path(base / LOGS[args.log], config=cfg)
    store = mapper.evidence.store
    est = np.asarray(mapper.ml_particle().est, dtype=float)
    node = np.asarray(store.scan_node, dtype=int)
    t = np.asarray(store.scan_t, dtype=float)
    wheel_guess = np.asarray(store.scan_rel, dtype=float).copy()
    own = np.array([not store.holds_scan_points(i) for i in range(len(t))])  # before scan_relatives() drops them
    laser = np.array([w if lo is None else lo for w, lo in zip(wheel_guess, store.scan_lo_rel)])
    laser_icp, laser_reg = laser.copy(), own.copy()
    for i in np.flatnonzero(~own):  # the export's registration, from the laser odometry's guess
        res = store.register_export_scan(int(i), laser[i])
        if res is not None:
            laser_icp[i], laser_reg[i] = res.pose, True
    wheels = store.scan_relatives().copy()
    wheels_reg = np.asarray(store.scan_registered, dtype=bool).copy()
    order = np.argsort(t, kind="stable")
    scan_of = lambda ts: order[np.clip(np.searchsorted(t[order], ts), 0, len(t) - 1)]  # noqa: E731
    i1, i2 = scan_of(rel.t1), scan_of(rel.t2)
    dt = np.abs(rel.t2 - rel.t1)
    both_reg = wheels_reg[i1] & wheels_reg[i2]
    mid = ~own
    result: dict[str, object] = {
        "log": args.log, "seed": args.seed, "settings": args.set, "nodes": len(store.nodes),
        "in_between_scans": int(mid.sum()),
        "registered_from_wheels": round(float(wheels_reg[mid].mean()), 4),
        "registered_from_laser": round(float(laser_reg[mid].mean()), 4), "variants": {},
    }  # fmt: skip
    for name, relatives in (("wheels", wheels), ("laser", laser), ("laser_icp", laser_icp)):
        traj = Trajectory(t=t[order], poses=compose(est[node], relatives)[order])
        trans, rot, used = errors(traj, rel)
        rows: dict[str, object] = {"all": [int(used.sum()), round(float(trans[used].mean()), 4),
                                           round(float(rot[used].mean()), 3)]}  # fmt: skip
        gaps = {"<1 s": dt < 1, "1-10 s": (dt >= 1) & (dt < 10), "<10 s": dt < 10, ">=10 s": dt >= 10}
        kinds = {"any": np.ones(len(dt), bool), "node-mid": own[i1] ^ own[i2], "mid-mid": ~own[i1] & ~own[i2],
                 "same": node[i1] == node[i2], "across": node[i1] != node[i2],
                 "both registered from wheels": both_reg, "one on the wheels": ~both_reg}  # fmt: skip
        for g, gm in gaps.items():
            for k, km in kinds.items():
                m = used & gm & km
                if m.any():
                    rows[f"{g} {k}"] = [int(m.sum()), round(float(trans[m].mean()), 4),
                                        round(float(rot[m].mean()), 3)]  # fmt: skip
        result["variants"][name] = rows  # type: ignore[index]
        print(name, rows["all"], rows.get("<10 s any"), rows.get(">=10 s any"), flush=True)
    out = Path(args.out)
    write_results(out.with_suffix(".json"), result)
    write_results(out.with_suffix(".md"), markdown(result))


def markdown(r: dict) -> str:  # type: ignore[type-arg]
    v = r["variants"]
    lines = [f"# In-between scans of the export, {r['log']} seed {r['seed']} ({' '.join(r['settings'])})", "",
             f"{r['nodes']} nodes, {r['in_between_scans']} in-between scans; registered to their node from the "
             f"wheels {r['registered_from_wheels']:.1%}, from the laser odometry {r['registered_from_laser']:.1%}.",
             "", "| relations | " + " | ".join(f"{k}: n, m (deg)" for k in v) + " |", "|---|" + "---|" * len(v)]
    for key in v["wheels"]:
        cells = [f"{v[k][key][0]}, {v[k][key][1]:.4f} ({v[k][key][2]:.2f})" if key in v[k] else "–" for k in v]
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
