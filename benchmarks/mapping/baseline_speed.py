"""Paired speed against an older commit's code: a candidate configuration of the current tree, the older commit with
its own defaults, and the current tree's defaults, mapping the same inputs in one run.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.baseline_speed --baseline-commit COMMIT
        --set SECTION.FIELD=VALUE [--set ...] [--targets tour:300,intel:300] [--rounds 5,3] [--particles 10]
        [--warm-nodes 0] [--out PATH] [--runs LOG]

Issue 18's speed clause compares against "today's code", the code of the day the issue was filed (64ba951).
``git archive COMMIT`` is unpacked into a temporary folder; every run is a fresh process of
:mod:`benchmarks.mapping.tree_speed_child` (see there for what is timed: CPU of the pushes up to the N-th node,
the region-match workers included, the events read and any odometry-delay pre-pass excluded), with ``cwd`` and
``PYTHONPATH`` the tree it maps with. Arms: ``candidate`` (the current tree with the ``--set`` options),
``baseline`` (COMMIT's tree, its defaults, unpatched), ``defaults`` (the current tree's defaults). Each arm is
run once untimed first (``--warm-nodes`` nodes of the first target, 0 = all of it: numba's caches of each tree),
then round after round every arm once, the order reversed every other round (``paired_speed.schedule`` with
``swap``), the output of ``uptime`` recorded at the start of each round.

Targets: ``tour:N`` is the speed tour of :func:`benchmarks.mapping.speed.make_tour` written once by the current
tree to a tour-log folder (``shared/spec/tour-log.md``) that both trees read with their own readers; ``LOG:N``
(``benchmarks.mapping.slam_relations.LOGS``) is that log's file, read by each tree's own reader. Every run stops
at its N-th node (0: every event). Per target and arm: every round's CPU (and wall) ms/node and their median;
per round the ratios candidate / baseline, candidate / defaults and baseline / defaults, and their medians and
ranges. ``--runs LOG`` summarises the JSON lines an earlier invocation printed (one stopped early). Writes
benchmarks/results/baseline_speed.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from benchmarks.cli import config_overrides
from benchmarks.mapping.paired_speed import schedule, summarise
from benchmarks.provenance import write_results

ROOT = Path(__file__).resolve().parents[2]
CHILD = Path(__file__).resolve().with_name("tree_speed_child.py")
CANDIDATE, BASELINE, DEFAULTS = "candidate", "baseline", "defaults"
ARMS = (CANDIDATE, BASELINE, DEFAULTS)
RATIOS = ((CANDIDATE, BASELINE), (CANDIDATE, DEFAULTS), (BASELINE, DEFAULTS))


def round_rows(runs: list[dict[str, object]], key: str = "cpu_ms_per_node") -> list[dict[str, object]]:
    """One row per round of ``runs`` (rows with ``round``, ``arm``, ``key``, optional ``uptime``): each arm's value,
    the run order, the round's uptime, and each ratio of :data:`RATIOS` (``"candidate/baseline"``, ...) of that
    round's own runs (None when one of the two is missing)."""
    out: list[dict[str, object]] = []
    for rnd in sorted({int(r["round"]) for r in runs}):  # type: ignore[call-overload]
        mine = [r for r in runs if int(r["round"]) == rnd]  # type: ignore[call-overload]
        value = {str(r["arm"]): float(r[key]) for r in mine}  # type: ignore[arg-type]
        row: dict[str, object] = {"round": rnd, "order": [str(r["arm"]) for r in mine],
                                  "uptime": next((r["uptime"] for r in mine if r.get("uptime")), None), **value}
        for num, den in RATIOS:
            ok = num in value and den in value and value[den] > 0
            row[f"{num}/{den}"] = round(value[num] / value[den], 3) if ok else None
        out.append(row)
    return out


def ratio_summary(runs: list[dict[str, object]], key: str = "cpu_ms_per_node") -> dict[str, dict[str, object]]:
    """Each ratio of :data:`RATIOS` over the rounds (:func:`paired_speed.summarise` against its denominator arm):
    every round's ratio, median, min, max."""
    out: dict[str, dict[str, object]] = {}
    for num, den in RATIOS:
        s = summarise(runs, key, base_arm=den).get(num)
        if s is not None:
            out[f"{num}/{den}"] = {k: s[k] for k in ("ratios", "ratio_median", "ratio_min", "ratio_max")}
    return out


def _input(target: str, tmp: Path) -> tuple[str, int, str]:
    """(input path, nodes, label) of a target ``kind:N``; a tour is written to ``tmp`` once."""
    kind, _, n = target.partition(":")
    nodes = int(n or 0)
    if kind == "tour":
        from benchmarks.mapping.speed import make_tour
        from mapping.io.tour_writer import write_tour

        folder = tmp / f"tour{nodes}"
        if not (folder / "tour.jsonl").is_file():
            write_tour(folder, make_tour(nodes).events)
        return str(folder), nodes, f"speed tour (office_g), {nodes} nodes, as a tour-log folder"
    from benchmarks.mapping.slam_relations import LOGS, data_dir

    if kind not in LOGS:
        raise SystemExit(f"--targets {target}: expected tour:N or one of {', '.join(LOGS)} with :N")
    return str(data_dir() / "carmen_slam_benchmark" / LOGS[kind]), nodes, f"{kind}, " + (
        f"first {nodes} nodes" if nodes else "whole log")


def run_arm(tree: Path, path: str, nodes: int, particles: int, sets: list[str]) -> dict[str, object]:
    """One child run mapping ``path`` with the ``mapping`` package of ``tree``."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "PYTHONPATH": str(tree)}
    cmd = [sys.executable, "-P", str(CHILD), "--input", path, "--nodes", str(nodes), "--particles", str(particles),
           *(x for s in sets for x in ("--set", s))]
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tree)
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} in {tree} failed:\n{res.stderr[-3000:]}")
    row = json.loads(res.stdout.strip().splitlines()[-1])
    if Path(str(row["tree"])) != tree.resolve():
        raise SystemExit(f"the child mapped with {row['tree']}, not {tree}")
    return row


def _fmt(x: object, digits: int = 2) -> str:
    return "-" if x is None else f"{x:.{digits}f}"  # type: ignore[str-format]


def report(runs: list[dict[str, object]], meta: dict[str, object]) -> str:
    """Markdown: the arms, then per target the medians, the per-round table and the ratio summary (CPU and wall)."""
    lines = [f"# Paired speed against commit {meta['baseline_commit']}, {meta['particles']} particles, "
             "one thread per process", "",
             f"- `{CANDIDATE}`: the current tree with " + " ".join(f"--set {s}" for s in meta["sets"]),  # type: ignore[attr-defined]
             f"- `{BASELINE}`: `git archive {meta['baseline_commit']}` with its own defaults",
             f"- `{DEFAULTS}`: the current tree's defaults", "",
             "CPU ms/node of the pushes up to the N-th node (region-match workers included; reading the input "
             "and the odometry-delay pre-pass excluded). Ratios are of each round's own runs."]
    timed = [r for r in runs if int(r["round"]) >= 0]  # type: ignore[call-overload]
    for target in dict.fromkeys(str(r["target"]) for r in timed):
        mine = [r for r in timed if r["target"] == target]
        lines += ["", f"## {mine[0]['label']}", ""]
        for key, what in (("cpu_ms_per_node", "CPU"), ("ms_per_node", "wall")):
            per = summarise(mine, key, base_arm=BASELINE)
            lines += [f"{what} ms/node, median over rounds: " + ", ".join(
                f"{a} {per[a]['median']:.1f}" for a in ARMS if a in per) + ".", ""]
            ratios = ratio_summary(mine, key)
            lines += [f"| {what} ratio | every round | median | min-max |", "|---|---|---|---|"]
            lines += [f"| {name} | {', '.join(f'{x:.2f}' for x in s['ratios'])} | {_fmt(s['ratio_median'])} "  # type: ignore[attr-defined]
                      f"| {_fmt(s['ratio_min'])}-{_fmt(s['ratio_max'])} |" for name, s in ratios.items()]
            lines.append("")
        lines += ["| round | order | uptime at start | " + " | ".join(f"{a} CPU ms/node" for a in ARMS)
                  + " | " + " | ".join(f"{n}/{d}" for n, d in RATIOS) + " |",
                  "|---" * (3 + len(ARMS) + len(RATIOS)) + "|"]
        for row in round_rows(mine):
            lines.append(f"| {row['round']} | {', '.join(row['order'])} | {row['uptime']} | "  # type: ignore[arg-type]
                         + " | ".join(_fmt(row.get(a), 1) for a in ARMS) + " | "
                         + " | ".join(_fmt(row[f'{n}/{d}'], 3) for n, d in RATIOS) + " |")
    lines += ["", "Every run, in order (round -1: the untimed warm-up of each arm):", "",
              "| target | round | arm | nodes | events pushed | last t | CPU ms/node | wall ms/node | workers "
              "| delay pre-pass CPU s | peak RSS MB | load before | after |", "|---" * 13 + "|"]
    for r in runs:
        lines.append(f"| {r['target']} | {r['round']} | {r['arm']} | {r['nodes']} | {r['events_pushed']} | "
                     f"{r['last_t']} | {r['cpu_ms_per_node']} | {r['ms_per_node']} | {r['child_processes']} | "
                     f"{_fmt(r.get('delay_estimate_cpu_s'), 1)} | {r['peak_rss_mb']} | "
                     f"{' '.join(map(str, r['load_before']))} | {' '.join(map(str, r['load_after']))} |")  # type: ignore[call-overload]
    lines += ["", "Issue 18's bound: the candidate's ms/node no more than 1.5x today's (the baseline commit's)."]
    return "\n".join(lines) + "\n"


def archived_tree(commit: str, parent: Path) -> Path:
    """``git archive COMMIT`` of this checkout unpacked as ``parent/tree-COMMIT``: an older commit's code, unpatched."""
    tree = parent / f"tree-{commit}"
    tree.mkdir()
    archive = subprocess.run(["git", "archive", commit], cwd=ROOT, check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    return tree


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--baseline-commit", default="64ba951", help="the commit whose code is the baseline "
                    "(default: 64ba951, main on the day issue 18 was filed)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="the candidate's options (at least one)")
    ap.add_argument("--targets", default="tour:300,intel:300", help="comma-separated tour:N or LOG:N (0: all)")
    ap.add_argument("--rounds", default="5,3", help="rounds per target: one number or one per target")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--warm-nodes", type=int, default=0, help="nodes of each arm's warm-up run (0: the first target)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "baseline_speed"))
    ap.add_argument("--runs", type=Path, default=None, metavar="LOG",
                    help="no runs: summarise the per-run JSON lines an earlier invocation printed")
    args = ap.parse_args()
    commit = subprocess.run(["git", "rev-parse", "--short", args.baseline_commit], cwd=ROOT, check=True,
                            capture_output=True, text=True).stdout.strip()
    meta: dict[str, object] = {"baseline_commit": commit, "particles": args.particles, "sets": args.set}
    runs: list[dict[str, object]] = []
    if args.runs is not None:
        runs = [json.loads(line) for line in args.runs.read_text().splitlines() if line.startswith("{")]
        meta["sets"] = next((r["sets"] for r in runs if r["arm"] == CANDIDATE), [])
    else:
        if not args.set:
            raise SystemExit("--set: give the candidate's options")
        config_overrides(args.set)  # refused now, not in a child
        targets = args.targets.split(",")
        rounds = [int(x) for x in args.rounds.split(",")]
        if len(rounds) not in (1, len(targets)):
            raise SystemExit("--rounds: one number or one per target")
        rounds = rounds * len(targets) if len(rounds) == 1 else rounds
        with tempfile.TemporaryDirectory(prefix="semmap-baseline-") as tmp_name:
            tmp = Path(tmp_name)
            old = archived_tree(commit, tmp)
            trees = {CANDIDATE: ROOT, BASELINE: old, DEFAULTS: ROOT}
            sets = {CANDIDATE: list(args.set), BASELINE: [], DEFAULTS: []}
            inputs = [(t, *_input(t, tmp)) for t in targets]
            plan = [(t, path, n, label, -1, arm) for t, path, n, label in inputs[:1] for arm in ARMS]
            plan = [(t, path, args.warm_nodes or n, label, rnd, arm) for t, path, n, label, rnd, arm in plan]
            for (t, path, n, label), k in zip(inputs, rounds):
                plan += [(t, path, n, label, rnd, arm) for rnd, arm in schedule(list(ARMS), k, swap=True)]
            uptime, current = "", None
            for target, path, nodes, label, rnd, arm in plan:
                if (target, rnd) != current:
                    current = (target, rnd)
                    uptime = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
                row = {"target": target, "label": label, "round": rnd, "arm": arm, "uptime": uptime,
                       **run_arm(trees[arm], path, nodes, args.particles, sets[arm])}
                row["input"] = row["input"].replace(tmp_name, "$TMP")  # type: ignore[attr-defined]
                runs.append(row)
                print(json.dumps(row), flush=True)
    out = Path(args.out)
    timed = [r for r in runs if int(r["round"]) >= 0]  # type: ignore[call-overload]
    summary = {t: {key: {"arms": summarise(mine, key, base_arm=BASELINE), "ratios": ratio_summary(mine, key),
                         "rounds": round_rows(mine, key)} for key in ("cpu_ms_per_node", "ms_per_node")}
               for t in dict.fromkeys(str(r["target"]) for r in timed)
               for mine in [[r for r in timed if r["target"] == t]]}
    write_results(out.with_suffix(".json"), {**meta, "summary": summary, "runs": runs}, indent=1)
    text = report(runs, meta)
    write_results(out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
