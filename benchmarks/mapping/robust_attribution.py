"""What each option group of the ``robust`` profile costs in CPU beyond the defaults (issue 18's speed clause).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.robust_attribution [--target tour:300] [--rounds 3]
        [--groups lo,export,pcm,auto,pr,sa,rev,fin] [--arms minus,plus] [--plus-groups G,...] [--warmup]
        [--jobs 1] [--particles 10] [--out PATH]

``robust``'s overrides (:mod:`mapping.config_profiles`) are split into groups (:data:`GROUPS`): the laser odometry
(scan odometry, slip, reverse, finish-local refinement), its export as the trajectory, PCM with the odometry's
covariance, the delay pre-pass (``nodes.odometry_delay_auto``), place recognition with its submap verification,
spatial ambiguity (SA), revisit weighting with agreeing revisits (REV/AGREE) and the finish round's graph-wide
test. Arms: the defaults, ``robust``, ``robust`` minus each group (its fields back at their defaults) and the
defaults plus each group alone. Every arm maps the target once per round in a fresh process (timed as
:func:`benchmarks.mapping.paired_speed.run_child` times it: CPU of the mapper and its region-match workers, the
delay pre-pass apart; the target's events made once and read by every run), the arm order reversed every other
round, ``--jobs`` runs at once in that order, so load changes fall on all arms. Per arm: CPU
ms/node every round, the median, the paired difference to the same round's defaults and to ``robust`` (median,
min, max), and the pre-pass CPU. Writes OUT.{json,md} (default benchmarks/results/robust_attribution_tour300).
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.mapping.paired_speed import schedule
from benchmarks.provenance import write_results
from mapping.config_profiles import PROFILES

ROOT = Path(__file__).resolve().parents[2]
ROBUST = PROFILES["robust"].overrides
GROUPS: dict[str, tuple[str, ...]] = {
    "lo": ("nodes.scan_odometry", "nodes.scan_odometry_slip_deg", "nodes.scan_odometry_reverse",
           "pose_graph.finish_local_radius"),
    "export": ("nodes.export_scan_odometry",),
    "pcm": ("closures.pcm_chi2", "closures.odometry_sigma_scale"),
    "auto": ("nodes.odometry_delay_auto",),
    "pr": tuple(k for k in ROBUST if k.startswith("place_recognition.")),
    "sa": ("closures.spatial_ambiguity_nodes",),
    "rev": ("weights.revisit_closures", "weights.revisit_agreeing_chi2"),
    "fin": ("closures.finish_graph_chi2",),
}
DEFAULTS, ROBUST_ARM = "defaults", "robust"


def arm_sets(groups: list[str], kinds: tuple[str, ...] = ("minus", "plus"),
             plus_groups: list[str] | None = None) -> dict[str, list[str]]:
    """Arm name -> ``--set`` items (on the defaults): ``defaults``, ``robust``, ``robust-G`` per group and ``+G`` per
    group of ``plus_groups`` (default: ``groups``)."""
    def items(keys: list[str]) -> list[str]:
        return [f"{k}={json.dumps(ROBUST[k])}" for k in keys]

    out = {DEFAULTS: [], ROBUST_ARM: items(list(ROBUST))}
    for g in groups if "minus" in kinds else []:
        out[f"robust-{g}"] = items([k for k in ROBUST if k not in GROUPS[g]])
    for g in (groups if plus_groups is None else plus_groups) if "plus" in kinds else []:
        out[f"+{g}"] = items(list(GROUPS[g]))
    return out


def paired(runs: list[dict[str, object]], arm: str, base: str, key: str) -> dict[str, float | None]:
    """``arm`` minus ``base`` of ``key`` round by round: median, min, max (None without a common round)."""
    b = {r["round"]: float(r[key]) for r in runs if r["arm"] == base}  # type: ignore[arg-type]
    d = [float(r[key]) - b[r["round"]] for r in runs if r["arm"] == arm and r["round"] in b]  # type: ignore[arg-type]
    if not d:
        return {"median": None, "min": None, "max": None}
    return {"median": round(float(np.median(d)), 2), "min": round(min(d), 2), "max": round(max(d), 2)}


def summary(runs: list[dict[str, object]], names: list[str]) -> dict[str, dict[str, object]]:
    out: dict[str, dict[str, object]] = {}
    for name in names:
        mine = [r for r in runs if r["arm"] == name]
        vals = [float(r["cpu_ms_per_node"]) for r in mine]  # type: ignore[arg-type]
        pre = [float(r["delay_estimate_cpu_s"]) for r in mine if r.get("delay_estimate_cpu_s") is not None]  # type: ignore[arg-type]
        out[name] = {"cpu_ms_per_node": vals, "median": float(np.median(vals)) if vals else None,
                     "vs_defaults": paired(runs, name, DEFAULTS, "cpu_ms_per_node"),
                     "vs_robust": paired(runs, name, ROBUST_ARM, "cpu_ms_per_node"),
                     "prepass_cpu_s": pre, "prepass_median_s": float(np.median(pre)) if pre else None}
    return out


def _f(x: object) -> str:
    return "-" if x is None else f"{x:.1f}"  # type: ignore[str-format]


def report(target: str, runs: list[dict[str, object]], named: dict[str, list[str]]) -> str:
    s = summary(runs, list(named))
    nodes = sorted({int(r["nodes"]) for r in runs})  # type: ignore[call-overload]
    loads = [x for r in runs for x in (r["load_before"][0], r["load_after"][0])]  # type: ignore[index]
    lines = [f"# CPU of each `robust` option group, {target} ({'/'.join(map(str, nodes))} nodes), "
             f"{max(int(r['round']) for r in runs) + 1} rounds, load {min(loads):.1f}-{max(loads):.1f}", "",
             "CPU ms/node of the mapper and its region-match workers (the delay pre-pass apart, in seconds). "
             "Paired differences: the arm minus the same round's defaults / `robust` run (median, min-max).", "",
             "Groups: " + "; ".join(f"`{g}` = {', '.join(k.split('.', 1)[1] for k in GROUPS[g])}"
                                    for g in GROUPS if f"+{g}" in named), "",
             "| arm | CPU ms/node, every round | median | minus defaults | minus robust | pre-pass CPU s |",
             "|---|---|---|---|---|---|"]
    for name, row in s.items():
        vd, vr = row["vs_defaults"], row["vs_robust"]
        lines.append(f"| {name} | {', '.join(f'{v:.1f}' for v in row['cpu_ms_per_node'])} | {_f(row['median'])} "  # type: ignore[union-attr]
                     f"| {_f(vd['median'])} ({_f(vd['min'])} to {_f(vd['max'])}) "  # type: ignore[index]
                     f"| {_f(vr['median'])} ({_f(vr['min'])} to {_f(vr['max'])}) "  # type: ignore[index]
                     f"| {', '.join(f'{v:.1f}' for v in row['prepass_cpu_s']) or '-'} |")  # type: ignore[union-attr]
    lines += ["", "Every run, in order:", "", "| round | arm | nodes | CPU ms/node | pre-pass CPU s | delay s | load |",
              "|---|---|---|---|---|---|---|"]
    for r in runs:
        lines.append(f"| {r['round']} | {r['arm']} | {r['nodes']} | {r['cpu_ms_per_node']} | "
                     f"{_f(r.get('delay_estimate_cpu_s'))} | {r.get('delay_s')} | "
                     f"{r['load_before'][0]}-{r['load_after'][0]} |")  # type: ignore[index]
    return "\n".join(lines) + "\n"


def _target_events(target: str) -> list[object]:
    """The events of ``target`` (``tour:N``: the speed tour; ``LOG:N``: a real log, bags without camera frames)."""
    kind, _, n = target.partition(":")
    if kind == "tour":
        from benchmarks.mapping.speed import make_tour

        return list(make_tour(int(n or 0)).events)
    from benchmarks.mapping.slam_relations import LOGS, data_dir
    from mapping.io.sources import open_events

    return list(open_events(data_dir() / "carmen_slam_benchmark" / LOGS[kind]))


def run_child(events_file: Path, target: str, sets: list[str], particles: int) -> dict[str, object]:
    """One run in this process, as :func:`benchmarks.mapping.paired_speed.run_child` times it (the pushes up to the
    target's N-th node; CPU of this process and its region-match workers; the delay pre-pass apart), on events
    read from ``events_file``."""
    from benchmarks.cli import config_overrides
    from benchmarks.mapping.paired_speed import _cpu_seconds
    from mapping.config import SemmapConfig
    from mapping.filter import match_workers as mw
    from mapping.odometry_delay import with_estimated_delay
    from mapping.semantic_graph import SemanticGraphMapper

    load_before = os.getloadavg()
    with events_file.open("rb") as f:
        events = pickle.load(f)
    nodes = int(target.partition(":")[2] or 0)
    overrides = {"particles.count": particles, "particles.seed": 0, **config_overrides(sets)}
    config = SemmapConfig().with_overrides(overrides)
    pre0 = time.process_time()
    config = with_estimated_delay(config, events)  # nodes.odometry_delay_auto: the pre-pass, timed apart
    pre = time.process_time() - pre0 if overrides.get("nodes.odometry_delay_auto") else None
    mapper = SemanticGraphMapper(config)
    cpu0 = time.process_time()
    for ev in events:
        mapper.push(ev)
        if nodes and len(mapper.nodes) >= nodes:
            break
    cpu = time.process_time() - cpu0 + sum(_cpu_seconds(pid) for pid in mw.worker_pids())
    mw.shutdown()
    n = max(len(mapper.nodes), 1)
    return {"target": target, "sets": sets, "nodes": len(mapper.nodes), "cpu_ms_per_node": round(1000 * cpu / n, 2),
            "delay_s": config.nodes.odometry_delay_s, "delay_estimate_cpu_s": None if pre is None else round(pre, 2),
            "load_before": [round(x, 2) for x in load_before], "load_after": [round(x, 2) for x in os.getloadavg()]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--target", default="tour:300", help="tour:N or LOG:N (benchmarks.mapping.paired_speed)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--groups", default=",".join(GROUPS), help="comma-separated, of " + ", ".join(GROUPS))
    ap.add_argument("--plus-groups", default=None, help="the groups of the plus arms (default: --groups)")
    ap.add_argument("--arms", default="minus,plus", help="which group arms: minus (robust minus each), plus "
                    "(the defaults plus each), or both (beside the defaults and robust)")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "robust_attribution_tour300"))
    ap.add_argument("--warmup", action="store_true",
                    help="first one uncounted run of robust (a fresh clone compiles its kernels on the first run)")
    ap.add_argument("--runs", type=Path, default=None, metavar="LOG",
                    help="no runs: summarise the per-run JSON lines an earlier invocation printed")
    ap.add_argument("--jobs", type=int, default=1,
                    help="runs at once, in run order (the arms of a round side by side share the machine's load)")
    ap.add_argument("--set", action="append", default=[], help=argparse.SUPPRESS)  # a --child run's options
    ap.add_argument("--child", default="", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(run_child(Path(args.child), args.target, args.set, args.particles)))
        return
    groups = args.groups.split(",")
    plus_groups = None if args.plus_groups is None else args.plus_groups.split(",")
    unknown = [g for g in [*groups, *(plus_groups or [])] if g not in GROUPS]
    if unknown:
        raise SystemExit(f"--groups: unknown {unknown}; of {', '.join(GROUPS)}")
    named = arm_sets(groups, tuple(args.arms.split(",")), plus_groups)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    runs: list[dict[str, object]] = []
    if args.runs is not None:
        runs = [json.loads(line) for line in args.runs.read_text().splitlines() if line.startswith("{")]
    else:
        with tempfile.TemporaryDirectory(prefix="semmap-attr-") as tmp:
            events_file = Path(tmp) / "events.pickle"
            with events_file.open("wb") as f:  # the target's events made once, read by every run
                pickle.dump(_target_events(args.target), f)
            warm = [[(-1, ROBUST_ARM)]] if args.warmup else []
            order = schedule(list(named), args.rounds, swap=True)
            batches = [order[i:i + args.jobs] for i in range(0, len(order), args.jobs)]
            for batch in [*warm, *batches]:
                procs = [(rnd, name, subprocess.Popen(
                    [sys.executable, "-m", "benchmarks.mapping.robust_attribution", "--child", str(events_file),
                     "--target", args.target, "--particles", str(args.particles),
                     *(x for s in named[name] for x in ("--set", s))],
                    stdout=subprocess.PIPE, text=True, env=env, cwd=ROOT)) for rnd, name in batch]
                for rnd, name, proc in procs:
                    stdout, _ = proc.communicate()
                    if proc.returncode:
                        raise SystemExit(f"{name} round {rnd}: exit {proc.returncode}")
                    row = {"round": rnd, "arm": name, **json.loads(stdout.strip().splitlines()[-1])}
                    if rnd >= 0:  # round -1: --warmup
                        runs.append(row)
                        print(json.dumps(row), flush=True)
    out = Path(args.out)
    write_results(out.with_suffix(".json"), {"target": args.target, "groups": {g: list(GROUPS[g]) for g in groups},
                                             "arms": named, "summary": summary(runs, list(named)), "runs": runs},
                  indent=1)
    text = report(args.target, runs, named)
    write_results(out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
