"""Paired speed of a config change against the defaults: ms/node on a real log and on the simulated speed tour.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.paired_speed [--targets intel:300,tour:1000] [--pairs 3]
        [--profile NAME] [--set SECTION.FIELD=VALUE ...] [--singles] [--arm NAME:SECTION.FIELD=VALUE,...] [--particles 10] [--out PATH]

Each target is mapped by every arm in turn, round after round (defaults, candidate[, each option alone],
defaults, candidate, ...: ``--pairs`` rounds), each run in a fresh process, so that a change in the shared
machine's load falls on both sides of a pair. The candidate is the ``--set`` options (default: the three
consecutive-registration options of issue 18, none when ``--profile`` names a profile other than ``paper``); every arm
but the defaults starts from ``--profile``'s overrides (docs/config.md, "Profiles"); ``--singles`` adds one arm per option alone, ``--arm`` another
candidate of its own options (its name, a colon, comma-separated SECTION.FIELD=VALUE). A target is
``intel:N`` (the first N nodes of a real log of ``benchmarks.mapping.slam_relations``; ``intel:0`` the whole
log, ``finish()`` timed apart) or ``tour:N`` (the speed tour of ``benchmarks.mapping.speed``, N nodes).

Per run: wall ms/node (the pushes up to the N-th node, events read beforehand), CPU ms/node (this process and
its region-match workers), peak RSS, the load average before and after. With ``nodes.odometry_delay_auto`` the
delay is estimated from the target's events before the timed pushes (as :func:`mapping.pipeline.map_path` does
from the whole log; a tour's events are all of it) and that pre-pass's CPU seconds are reported apart. Per arm:
the median over rounds and the paired ratio arm / defaults of each round (median, min, max). ``--runs LOG``
summarises the per-run lines an earlier invocation printed (one stopped before its end). Writes
benchmarks/results/paired_speed.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.cli import config_overrides, profile_option
from benchmarks.provenance import write_results

ROOT = Path(__file__).resolve().parents[2]
CONSEC = ["nodes.register_min_fitness=0.3", "nodes.register_degenerate=true", "nodes.register_recovery=correlative"]
DEFAULTS = "defaults"


def arms(sets: list[str], singles: bool, extra: list[str] | None = None) -> dict[str, list[str]]:
    """Arm name -> its ``--set`` items: the defaults, the candidate (all of ``sets``), with ``singles`` one arm
    per item alone (when there are several), then one arm per ``extra`` item ``NAME:SECTION.FIELD=VALUE,...``
    (``--arm``: another candidate in the same rounds)."""
    out: dict[str, list[str]] = {DEFAULTS: [], "candidate": list(sets)}
    if singles and len(sets) > 1:
        out |= {item: [item] for item in sets}
    for spec in extra or []:
        name, sep, items = spec.partition(":")
        if not sep or not name or name in out or not items:
            raise SystemExit(f"--arm {spec}: expected NAME:SECTION.FIELD=VALUE[,...] with a new NAME")
        out[name] = items.split(",")
    return out


def schedule(names: list[str], pairs: int, *, swap: bool = False) -> list[tuple[int, str]]:
    """(round, arm) in run order: every arm once per round, in the given order, ``pairs`` rounds; with ``swap``
    the order is reversed every other round (a, b, c, then c, b, a), so no arm always runs first or last."""
    return [(r, name) for r in range(pairs) for name in (names[::-1] if swap and r % 2 else names)]


def summarise(
    runs: list[dict[str, object]], key: str = "ms_per_node", base_arm: str = DEFAULTS
) -> dict[str, dict[str, object]]:
    """Per arm of ``runs`` (rows with ``arm``, ``round`` and ``key``): every round's value, their median, and the
    ratio to ``base_arm``'s run of the same round (each round's, median, min, max). Rounds without a run of
    ``base_arm`` give no ratio."""
    base = {int(r["round"]): float(r[key]) for r in runs if r["arm"] == base_arm}  # type: ignore[arg-type]
    out: dict[str, dict[str, object]] = {}
    for name in dict.fromkeys(str(r["arm"]) for r in runs):
        mine = sorted((int(r["round"]), float(r[key])) for r in runs if r["arm"] == name)  # type: ignore[arg-type]
        ratios = [v / base[rnd] for rnd, v in mine if rnd in base and base[rnd] > 0]
        out[name] = {
            "values": [v for _, v in mine],
            "median": float(np.median([v for _, v in mine])),
            "ratios": [round(x, 3) for x in ratios],
            "ratio_median": float(np.median(ratios)) if ratios else None,
            "ratio_min": min(ratios) if ratios else None,
            "ratio_max": max(ratios) if ratios else None,
        }
    return out


def _cpu_seconds(pid: int) -> float:
    """utime + stime of a live process from /proc (Linux; 0 elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _events(target: str, tmp: str):  # type: ignore[no-untyped-def]
    """(events, nodes wanted, label, image dir) of a target ``kind:N``."""
    kind, _, n = target.partition(":")
    nodes = int(n or 0)
    if kind == "tour":
        from benchmarks.mapping.speed import make_tour

        return list(make_tour(nodes).events), nodes, f"speed tour (office_g), {nodes} nodes", None
    from benchmarks.mapping.slam_relations import LOGS, data_dir
    from mapping.io.sources import open_events, source_kind

    if kind not in LOGS:
        raise SystemExit(f"--targets {target}: expected tour:N or one of {', '.join(LOGS)} with :N")
    path = data_dir() / "carmen_slam_benchmark" / LOGS[kind]
    image_dir = Path(tmp) / "images" if source_kind(path) == "rosbag" else None
    events = list(open_events(path, image_dir=image_dir))
    return events, nodes, f"{kind}, " + (f"first {nodes} nodes" if nodes else "whole log"), image_dir


def run_child(target: str, sets: list[str], particles: int, profile: str = "paper") -> dict[str, object]:
    """One timed run in this process: profile ``profile``, then ``sets``."""
    from mapping.config import SemmapConfig
    from mapping.filter import match_workers as mw
    from mapping.odometry_delay import with_estimated_delay
    from mapping.semantic_graph import SemanticGraphMapper

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="semmap-speed-") as tmp:
        events, nodes, label, image_dir = _events(target, tmp)
        overrides = {"particles.count": particles, "particles.seed": 0, **config_overrides(sets, profile=profile)}
        if image_dir is not None:
            overrides["semantics.image_dir"] = tmp
        config = SemmapConfig().with_overrides(overrides)
        delay_cpu0 = time.process_time()
        config = with_estimated_delay(config, events)  # nodes.odometry_delay_auto: the pre-pass, timed apart
        delay_cpu = time.process_time() - delay_cpu0 if overrides.get("nodes.odometry_delay_auto") else None
        mapper = SemanticGraphMapper(config)
        cpu0, t0 = time.process_time(), time.perf_counter()
        per_node: list[float] = []
        last = t0
        for ev in events:
            if mapper.push(ev):
                now = time.perf_counter()
                per_node.append(now - last)
                last = now
            if nodes and len(mapper.nodes) >= nodes:
                break
        wall = time.perf_counter() - t0
        finish_s = None
        if not nodes:
            t1 = time.perf_counter()
            mapper.finish()
            finish_s = round(time.perf_counter() - t1, 2)
        cpu = time.process_time() - cpu0 + sum(_cpu_seconds(pid) for pid in mw.worker_pids())
        mw.shutdown()
    n = max(len(mapper.nodes), 1)
    return {
        "target": target,
        "label": label,
        "profile": profile,
        "sets": sets,
        "nodes": len(mapper.nodes),
        "ms_per_node": round(1000 * wall / n, 2),
        "ms_per_node_median": round(1000 * float(np.median(per_node)), 2) if per_node else None,
        "cpu_ms_per_node": round(1000 * cpu / n, 2),
        "finish_s": finish_s,
        "delay_s": config.nodes.odometry_delay_s,
        "delay_estimate_cpu_s": None if delay_cpu is None else round(delay_cpu, 2),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "regions_ml": len(mapper.ml_particle().topology.members),
        "load_before": [round(x, 2) for x in load_before],
        "load_after": [round(x, 2) for x in os.getloadavg()],
    }


def _fmt(x: object, digits: int = 2) -> str:
    return "-" if x is None else f"{x:.{digits}f}"  # type: ignore[str-format]


def report(targets: list[str], runs: list[dict[str, object]], named: dict[str, list[str]], particles: int,
           profile: str = "paper") -> str:
    """The markdown tables: per target and arm, medians and paired ratios (wall and CPU), then every run."""
    lines = [f"# Paired speed against the defaults, {particles} particles, one thread per process", ""]
    for name, sets in named.items():
        base = [f"--profile {profile}"] if profile != "paper" and name != DEFAULTS else []
        lines.append(f"- `{name}`: " + (" ".join([*base, *(f"--set {s}" for s in sets)]) or "the defaults"))
    for target in targets:
        mine = [r for r in runs if r["target"] == target]
        if not mine:
            continue
        wall, cpu = summarise(mine, "ms_per_node"), summarise(mine, "cpu_ms_per_node")
        lines += [
            "", f"## {mine[0]['label']}", "",
            "| arm | nodes | wall ms/node, every round | median | paired ratio median (min-max) "
            "| CPU ms/node median | CPU paired ratio median (min-max) |",
            "|---|---|---|---|---|---|---|",
        ]
        for name in wall:
            w, c = wall[name], cpu[name]
            nodes = sorted({int(r["nodes"]) for r in mine if r["arm"] == name})  # type: ignore[arg-type]
            lines.append(
                f"| {name} | {'/'.join(map(str, nodes))} | {', '.join(f'{v:.1f}' for v in w['values'])} "  # type: ignore[attr-defined]
                f"| {w['median']:.1f} | {_fmt(w['ratio_median'])} ({_fmt(w['ratio_min'])}-{_fmt(w['ratio_max'])}) "
                f"| {c['median']:.1f} | {_fmt(c['ratio_median'])} ({_fmt(c['ratio_min'])}-{_fmt(c['ratio_max'])}) |"
            )
    lines += ["", "Every run, in order:", "",
              "| # | target | round | arm | nodes | wall ms/node | median per node | CPU ms/node | finish s "
              "| delay estimate CPU s (delay s) | peak RSS MB | load avg before | after |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for i, r in enumerate(runs):
        lines.append(
            f"| {i} | {r['target']} | {r['round']} | {r['arm']} | {r['nodes']} | {r['ms_per_node']} | "
            f"{r['ms_per_node_median']} | {r['cpu_ms_per_node']} | {_fmt(r['finish_s'], 1)} | "
            f"{_fmt(r.get('delay_estimate_cpu_s'), 1)} ({_fmt(r.get('delay_s'), 3)}) | {r['peak_rss_mb']} | "
            f"{' '.join(map(str, r['load_before']))} | {' '.join(map(str, r['load_after']))} |"  # type: ignore[call-overload]
        )
    lines += ["", "Issue 18's bound: the candidate's ms/node no more than 1.5x the defaults' (paired, one run)."]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--targets", default="intel:300,tour:1000", help="comma-separated LOG:N or tour:N (0: all)")
    ap.add_argument("--pairs", type=int, default=3, help="rounds of every arm")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="the candidate's options (default: " + " ".join(CONSEC) + ")")
    ap.add_argument("--singles", action="store_true", help="also one arm per --set option alone")
    ap.add_argument("--arm", action="append", default=[], metavar="NAME:SECTION.FIELD=VALUE[,...]",
                    help="another candidate arm, mapped in the same rounds (repeatable)")
    profile_option(ap, help="the config profile every arm but the defaults starts from, its --set options applied "
                   "after (default: paper, the defaults; docs/config.md, \"Profiles\")")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "paired_speed"))
    ap.add_argument("--runs", type=Path, default=None, metavar="LOG",
                    help="no runs: summarise the per-run JSON lines an earlier invocation printed (one stopped early)")
    ap.add_argument("--child", default="", help=argparse.SUPPRESS)
    args = ap.parse_args()
    sets = args.set or ([] if args.profile != "paper" else CONSEC)
    if args.child:
        print(json.dumps(run_child(args.child, args.set, args.particles, args.profile)))
        return
    named = arms(sets, args.singles, args.arm)
    for items in named.values():
        config_overrides(items, profile=args.profile)  # refused now, not in a child
    targets = args.targets.split(",")
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    runs: list[dict[str, object]] = []
    if args.runs is not None:
        runs = [json.loads(line) for line in args.runs.read_text().splitlines() if line.startswith("{")]
        targets = list(dict.fromkeys(str(r["target"]) for r in runs))
        named = {str(r["arm"]): list(r["sets"]) for r in runs}  # type: ignore[call-overload]
        args.profile = next((str(r.get("profile", "paper")) for r in runs if r["arm"] != DEFAULTS), args.profile)
    for target in targets if args.runs is None else []:
        for rnd, name in schedule(list(named), args.pairs):
            profile = [] if name == DEFAULTS else ["--profile", args.profile]
            cmd = [sys.executable, "-m", "benchmarks.mapping.paired_speed", "--child", target,
                   "--particles", str(args.particles), *profile, *(x for s in named[name] for x in ("--set", s))]
            res = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True, cwd=ROOT)
            row = {"round": rnd, "arm": name, **json.loads(res.stdout.strip().splitlines()[-1])}
            runs.append(row)
            print(json.dumps(row), flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    summary = {t: {"wall": summarise([r for r in runs if r["target"] == t], "ms_per_node"),
                   "cpu": summarise([r for r in runs if r["target"] == t], "cpu_ms_per_node")} for t in targets}
    write_results(out.with_suffix(".json"), {"profile": args.profile, "arms": named, "summary": summary, "runs": runs},
                  indent=1)
    text = report(targets, runs, named, args.particles, args.profile)
    write_results(out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
