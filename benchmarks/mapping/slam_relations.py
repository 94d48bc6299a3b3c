"""Kümmerle et al. (2009) relations error of the exported trajectory on the real SLAM benchmark logs.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.slam_relations [--only intel,aces] [--particles 10]
        [--similarity points --alpha 50 --out benchmarks/results/mapping_relations_points]
        [--profile robust] [--set SECTION.FIELD=VALUE --out PATH]   (as benchmarks/mapping/quality.py's --set)
        [--seeds 0,1,2] [--png]

Reads ``$SEMMAP_DATA`` or ``../shared/data`` (carmen_slam_benchmark: the intel, aces, fr079 and fr-clinic
bags and the MIT CSAIL CARMEN log with their relation files), maps each with ``semmap``'s filter
(the same code as ``semmap map``), scores the per-scan TUM trajectory against the relations, and
writes benchmarks/results/mapping_relations.{json,md} beside the published numbers. The raw
odometry (the input's odometry at every scan) is scored too, as the floor.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.data import data_root
from benchmarks.cli import overrides_needing_out, profile_option
from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemmapConfig
from mapping.evaluation.relations import read_relations, relation_errors, relations_error
from mapping.io.sources import open_events
from mapping.io.tum import Trajectory
from mapping.map_export import occupancy_grid, trajectory
from mapping.odometry import posed_scans
from mapping.pipeline import map_path
from mapping.trace import EdgesProposed, MapperEvent

ROOT = Path(__file__).resolve().parents[2]

# Kümmerle et al. 2009, translational error (m): graph mapping, GMapping (SOURCE.md of the data folder).
PUBLISHED = {
    "intel": (0.031, 0.070),
    "aces": (0.044, 0.060),
    "fr079": (0.056, 0.061),
    "mit-csail": (0.004, 0.049),
    "fr-clinic": (0.143, 0.637),
}
LOGS = {
    "intel": "rosbag/intel.sort.bag",
    "aces": "rosbag/aces.sort.bag",
    "fr079": "rosbag/fr079.sort.bag",
    "fr-clinic": "rosbag/fr-clinic_robotlaser.sort.bag",
    "mit-csail": "logs/mit-csail.clf",
}


def data_dir() -> Path:
    return data_root()


def odometry_trajectory(path: Path) -> Trajectory:
    pairs = list(posed_scans(open_events(path)))
    return Trajectory(t=np.array([s.t for s, _ in pairs]), poses=np.array([p for _, p in pairs]))


def split_stats(traj: Trajectory, relations) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """Mean translational error of relations under and over 10 s apart (local accuracy vs loop closure)."""
    err, used, _ = relation_errors(traj, relations)
    e = np.hypot(err[:, 0], err[:, 1])
    dt = np.abs(relations.t2 - relations.t1)
    short = used & (dt < 10.0)
    long = used & (dt >= 10.0)
    return {
        "short_mean_m": round(float(e[short].mean()), 4) if short.any() else float("nan"),
        "long_mean_m": round(float(e[long].mean()), 4) if long.any() else float("nan"),
        "short_n": int(short.sum()),
        "long_n": int(long.sum()),
    }


def write_map_png(path: Path, mapper, *, resolution: float = 0.1) -> None:  # type: ignore[no-untyped-def]
    """The ML particle's occupancy grid with its node trajectory in red, as a PNG (single straight walls at a
    glance mean the map is globally consistent)."""
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    img, origin = occupancy_grid(mapper, resolution=resolution)
    rgb = np.repeat(img[:, :, None], 3, axis=2)
    est = mapper.ml_particle().est
    col = np.floor((est[:, 0] - origin[0]) / resolution).astype(int)
    row = img.shape[0] - 1 - np.floor((est[:, 1] - origin[1]) / resolution).astype(int)
    ok = (row >= 0) & (row < img.shape[0]) & (col >= 0) & (col < img.shape[1])
    rgb[row[ok], col[ok]] = (220, 0, 0)
    Image.fromarray(rgb).save(path)


def closure_agreement(mapper) -> list[int]:  # type: ignore[no-untyped-def]
    """For each region-edge constraint of the ML particle, how many of the particles hold the same one."""
    def held(p) -> set[tuple[int, int, bytes]]:  # type: ignore[no-untyped-def]
        return {(*f.keys, f.measurement.tobytes()) for f in p.poses.factors if f.kind == "constraint"}

    sets = [held(p) for p in mapper.particles]
    return sorted((sum(c in s for s in sets) for c in held(mapper.ml_particle())), reverse=True)


class FinishAgreement:
    """A mapper observer: :func:`closure_agreement` at the start of the finish round (the first end-of-tour
    :class:`~mapping.trace.EdgesProposed`), before that round's closures and the last resampling, which with
    ``weights.finish_rescore`` makes every particle a copy of the winner. ``mapper`` is set by map_path's progress."""

    def __init__(self) -> None:
        self.mapper = None
        self.agreement: list[int] | None = None

    def progress(self, mapper) -> None:  # type: ignore[no-untyped-def]
        self.mapper = mapper

    def __call__(self, ev: MapperEvent) -> None:
        if self.agreement is None and isinstance(ev, EdgesProposed) and ev.at_finish and self.mapper is not None:
            self.agreement = closure_agreement(self.mapper)


def disagreement(agreement: list[int] | None, particles: int) -> int | None:
    """Σ over the ML particle's closures of the particles that do not hold it."""
    return None if agreement is None else sum(particles - a for a in agreement)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default="", help="comma-separated subset of " + ",".join(LOGS))
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--seeds", default="0", help="comma-separated filter seeds; every log runs at each")
    ap.add_argument("--png", action="store_true", help="also write OUT_LOG_seedS.png: the map and its trajectory")
    ap.add_argument("--similarity", default=None, help="bisection similarity (default: the config's)")
    ap.add_argument("--alpha", type=float, default=None, help="eq. 6 alpha (default: the config's)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "mapping_relations"))
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="a config override (repeatable; needs --out)")
    profile_option(ap, help="config profile the --set options apply after (default: paper, the defaults; another "
                   "needs --out; docs/config.md, \"Profiles\")")
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given="--out" in sys.argv, profile=args.profile)
    if args.similarity is not None:
        overrides["regions.similarity"] = args.similarity
    if args.alpha is not None:
        overrides["regions.alpha"] = args.alpha
    base = data_dir() / "carmen_slam_benchmark"
    if not base.is_dir():
        sys.exit(f"real data not found at {base}: set SEMMAP_DATA")
    names = [n for n in LOGS if not args.only or n in args.only.split(",")]
    seeds = [int(s) for s in args.seeds.split(",")]
    rows = []
    for name, seed in ((n, s) for n in names for s in seeds):
        path = base / LOGS[name]
        rel = read_relations(base / "relations" / f"{name}.relations")
        cfg = SemmapConfig(particles=ParticleConfig(count=args.particles, seed=seed)).with_overrides(overrides)
        t0 = time.perf_counter()
        finish = FinishAgreement()
        mapper, _ = map_path(path, config=cfg, observers=[finish], progress=finish.progress)
        dt = time.perf_counter() - t0
        traj = trajectory(mapper)
        ours = relations_error(traj, rel)
        odo_traj = odometry_trajectory(path)
        odo = relations_error(odo_traj, rel)
        row = {
            "log": name,
            "seed": seed,
            "profile": args.profile,
            "settings": args.set,
            "odometry_delay_s": mapper.config.nodes.odometry_delay_s,  # as resolved by nodes.odometry_delay_auto
            "nodes": len(mapper.nodes),
            "scans": len(traj),
            "seconds": round(dt, 1),
            "ms_per_node": round(1000 * dt / max(len(mapper.nodes), 1), 1),
            "regions": len(mapper.ml_particle().topology.members),
            "closures_kept": len(mapper.ml_particle().topology.accepted),
            "closures_refuted": mapper.ml_particle().closures_refuted,
            "closure_agreement": closure_agreement(mapper),
            "closure_agreement_at_finish": finish.agreement,
            "ess_mean": round(float(np.mean(mapper.ess_history)), 2),
            "ess_min": round(float(np.min(mapper.ess_history)), 2),
            "resamples": mapper.resamples,
            "trans_mean_m": round(ours.translation_m.mean, 4),
            "trans_std_m": round(ours.translation_m.std, 4),
            "trans_max_m": round(ours.translation_m.max, 4),
            "rot_mean_deg": round(ours.rotation_deg.mean, 3),
            "rot_std_deg": round(ours.rotation_deg.std, 3),
            "used": ours.used,
            "missing": ours.missing,
            "odometry_trans_mean_m": round(odo.translation_m.mean, 4),
            "published_graph_m": PUBLISHED[name][0],
            "published_gmapping_m": PUBLISHED[name][1],
            **split_stats(traj, rel),
        }
        if args.png:
            write_map_png(Path(f"{args.out}_{name}_seed{seed}.png"), mapper)
        rows.append(row)
        print(json.dumps(row), flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_results(out.with_suffix(".json"), rows, indent=1)
    regions = SemmapConfig().with_overrides(overrides).regions
    lines = [
        f"# Kümmerle relations error of semmap's trajectory ({args.particles} particles, seeds {args.seeds}, "
        f"bisection similarity {regions.similarity}, alpha {regions.alpha:g}"
        + (f", profile {args.profile}" if args.profile != "paper" else "")
        + (f", {' '.join(args.set)})" if args.set else ")"),
        "",
        "| log | seed | nodes | translational m (mean ± std, max) | rotational deg | relations < 10 s apart | ≥ 10 s apart "
        "| raw odometry | graph mapping (2009) | GMapping | ms/node | ESS mean / min | disagreement, finish round → end |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['log']} | {r['seed']} | {r['nodes']} | {r['trans_mean_m']:.3f} ± {r['trans_std_m']:.3f}, {r['trans_max_m']:.2f} "
            f"| {r['rot_mean_deg']:.2f} ± {r['rot_std_deg']:.2f} | {r['short_mean_m']:.3f} (n={r['short_n']}) "
            f"| {r['long_mean_m']:.3f} (n={r['long_n']}) | {r['odometry_trans_mean_m']:.3f} | {r['published_graph_m']} "
            f"| {r['published_gmapping_m']} | {r['ms_per_node']} | {r['ess_mean']} / {r['ess_min']} "
            f"| {disagreement(r['closure_agreement_at_finish'], args.particles)} → "
            f"{disagreement(r['closure_agreement'], args.particles)} |"
        )
    lines += [
        "",
        "Relations under 10 s apart measure local accuracy (scan registration); those 10 s or more apart need loop",
        "closure, which in this filter happens only through region edges accepted by scan matching (§IV-A.2).",
        "Disagreement: over the ML particle's closures, the particles (of the count) that do not hold each, at the start",
        "of the finish round (the ML particle then) and at the end (after the last resampling).",
    ]
    write_results(out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
