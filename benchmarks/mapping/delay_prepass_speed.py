"""CPU of the odometry-delay pre-pass (``nodes.odometry_delay_auto``) of a baseline commit and of this tree,
alternated round by round on the same events, and whether both find the same estimate (issue 18's speed clause).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.delay_prepass_speed [--baseline-commit fd417bc]
        [--targets tour:300,intel] [--rounds 3] [--jobs 1] [--profile robust] [--out PATH]

Each target's events are made once (``tour:N``: the speed tour of :func:`benchmarks.mapping.speed.make_tour`;
a log name: the whole real log of :mod:`benchmarks.mapping.slam_relations`, as :func:`mapping.pipeline.map_path`
reads it before mapping) and pickled; every run is a fresh process with the ``mapping`` package of one tree that
unpickles them and times :func:`mapping.odometry_delay.estimate_log_delay` under the profile's config by
``time.process_time`` (the first run of each tree per target is an uncounted warm-up: kernel caches; ``--jobs``
runs at once, in run order). Per target
and tree: CPU seconds every round, the median, the paired ratio this tree / baseline, and the
:class:`~mapping.odometry_delay.DelayEstimate` of each (which must agree field for field when the change is exact).
Writes OUT.{json,md} (default benchmarks/results/delay_prepass_speed).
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

from benchmarks.mapping.baseline_speed import archived_tree
from benchmarks.provenance import write_results

ROOT = Path(__file__).resolve().parents[2]
CURRENT, BASELINE = "current", "baseline"


def _events(target: str) -> list[object]:
    kind, _, n = target.partition(":")
    if kind == "tour":
        from benchmarks.mapping.speed import make_tour

        return list(make_tour(int(n or 0)).events)
    from benchmarks.mapping.slam_relations import LOGS, data_dir
    from mapping.io.sources import open_events

    if kind not in LOGS:
        raise SystemExit(f"--targets {target}: expected tour:N or one of {', '.join(LOGS)}")
    return list(open_events(data_dir() / "carmen_slam_benchmark" / LOGS[kind]))


def child(events_file: Path, profile: str) -> dict[str, object]:
    """One timed pre-pass with this process's ``mapping`` package."""
    import mapping
    from mapping.config import SemmapConfig
    from mapping.config_profiles import profile_overrides
    from mapping.odometry_delay import estimate_log_delay

    with events_file.open("rb") as f:
        events = pickle.load(f)
    config = SemmapConfig().with_overrides(profile_overrides(profile, {}))
    load = os.getloadavg()[0]
    cpu0 = time.process_time()
    est = estimate_log_delay(events, config)
    cpu = time.process_time() - cpu0
    return {"tree": str(Path(mapping.__file__).resolve().parents[1]), "cpu_s": round(cpu, 3),
            "estimate": est.model_dump(), "load": [round(load, 2), round(os.getloadavg()[0], 2)]}


def report(runs: list[dict[str, object]], meta: dict[str, object]) -> str:
    lines = [f"# The odometry-delay pre-pass's CPU, {meta['baseline_commit']} against this tree "
             f"(`--profile {meta['profile']}`)", "",
             "CPU seconds of `estimate_log_delay` on the whole input (fresh process per run, arms alternated).", "",
             "| target | tree | CPU s, every round | median | this tree / baseline, paired (min-max) | delay s | "
             "matches / scans | passes | same estimate |", "|---|---|---|---|---|---|---|---|---|"]
    for target in dict.fromkeys(str(r["target"]) for r in runs):
        mine = [r for r in runs if r["target"] == target]
        base = {r["round"]: float(r["cpu_s"]) for r in mine if r["arm"] == BASELINE}  # type: ignore[arg-type]
        ests = {str(r["arm"]): r["estimate"] for r in mine}
        for arm in (BASELINE, CURRENT):
            vals = [float(r["cpu_s"]) for r in mine if r["arm"] == arm]  # type: ignore[arg-type]
            ratios = [float(r["cpu_s"]) / base[r["round"]] for r in mine  # type: ignore[arg-type]
                      if r["arm"] == arm and r["round"] in base]
            e = ests[arm]
            same = all(r["estimate"] == ests[BASELINE] for r in mine)
            ratio = (f"{np.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f})"
                     if arm == CURRENT and ratios else "-")
            lines.append(f"| {target} | {arm} | {', '.join(f'{v:.2f}' for v in vals)} | {np.median(vals):.2f} | "
                         f"{ratio} | {e['delay_s']:.2f} | {e['matches']} / {e['scans']} | {e['passes']} | "  # type: ignore[index]
                         f"{'yes' if same else 'NO'} |")
    lines += ["", "Every run, in order: " + "; ".join(
        f"{r['target']} r{r['round']} {r['arm']} {r['cpu_s']} s (load {r['load'][0]}-{r['load'][1]})"  # type: ignore[index]
        for r in runs)]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--baseline-commit", default="fd417bc", help="the commit whose pre-pass is the baseline")
    ap.add_argument("--targets", default="tour:300,intel", help="comma-separated tour:N or log names")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=1, help="runs at once, in run order (a round's two trees side by side)")
    ap.add_argument("--profile", default="robust", help="the config profile (mapping/config_profiles.py)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "delay_prepass_speed"))
    ap.add_argument("--child", default="", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(Path(args.child), args.profile)))
        return
    commit = subprocess.run(["git", "rev-parse", "--short", args.baseline_commit], cwd=ROOT, check=True,
                            capture_output=True, text=True).stdout.strip()
    runs: list[dict[str, object]] = []
    with tempfile.TemporaryDirectory(prefix="semmap-prepass-") as tmp_name:
        tmp = Path(tmp_name)
        old = archived_tree(commit, tmp)
        trees = {BASELINE: old, CURRENT: ROOT}
        for target in args.targets.split(","):
            events_file = tmp / "events.pickle"
            with events_file.open("wb") as f:
                pickle.dump(_events(target), f)
            plan = [(-1, BASELINE), (-1, CURRENT)]
            plan += [(r, arm) for r in range(args.rounds) for arm in ((BASELINE, CURRENT) if r % 2 == 0
                                                                      else (CURRENT, BASELINE))]
            # the two warm-ups first, then --jobs runs at once in plan order
            for batch in [plan[:2], *(plan[i:i + args.jobs] for i in range(2, len(plan), args.jobs))]:
                env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
                procs = [(rnd, arm, subprocess.Popen(
                    [sys.executable, "-P", str(Path(__file__).resolve()), "--child", str(events_file),
                     "--profile", args.profile], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                    env={**env, "PYTHONPATH": str(trees[arm])}, cwd=ROOT)) for rnd, arm in batch]
                for rnd, arm, proc in procs:
                    stdout, stderr = proc.communicate()
                    if proc.returncode:
                        raise SystemExit(f"{arm} on {target} failed:\n{stderr[-3000:]}")
                    row = {"target": target, "round": rnd, "arm": arm, **json.loads(stdout.strip().splitlines()[-1])}
                    if Path(str(row["tree"])) != trees[arm].resolve():
                        raise SystemExit(f"the child ran {row['tree']}, not {trees[arm]}")
                    print(json.dumps({k: v for k, v in row.items() if k != "estimate"}), flush=True)
                    if rnd >= 0:
                        runs.append(row)
    meta = {"baseline_commit": commit, "profile": args.profile, "rounds": args.rounds}
    out = Path(args.out)
    write_results(out.with_suffix(".json"), {**meta, "runs": runs}, indent=1)
    text = report(runs, meta)
    write_results(out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
