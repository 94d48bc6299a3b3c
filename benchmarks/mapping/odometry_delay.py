"""Each real log's laser-vs-odometry delay estimated from the log alone, beside the delay its relations fit
(issue 18).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.odometry_delay [--logs intel,aces,fr079,fr-clinic,mit-csail]
        [--set SECTION.FIELD=VALUE ... --out PATH]

:func:`mapping.odometry_delay.estimate_log_delay` on each log (the laser odometry's full matches against the
wheels' heading change read ``d`` before each scan's stamp, ``d`` = 0 to 0.25 s by 0.01, ``--passes`` registration
passes, default 2; no ground truth, no
particle filter: seconds to a minute a log). ``RELATIONS_FIT`` is the delay that fits the wheels' heading change
best to the log's relations under 3 s apart (benchmarks/results/notes/issue18-loops.md, "Session 17, csailslip"),
the reference the estimate is compared with. Writes OUT.json (every score curve) and OUT.md (default OUT:
benchmarks/results/odometry_delay).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from benchmarks.cli import overrides_needing_out
from benchmarks.data import data_root, slam_logs
from benchmarks.mapping.slam_relations import LOGS
from benchmarks.provenance import write_results
from mapping.config import SemmapConfig
from mapping.io.sources import open_events
from mapping.odometry_delay import PASSES, estimate_log_delay

ROOT = Path(__file__).resolve().parents[2]
# The wheels' heading change against the relations under 3 s apart, least mean |error| (s; notes "csailslip").
RELATIONS_FIT = {"intel": 0.0, "aces": 0.08, "fr079": 0.14, "fr-clinic": 0.0, "mit-csail": 0.12}


def markdown(rows: list[dict], settings: list[str]) -> str:  # type: ignore[type-arg]
    lines = ["# Laser-vs-odometry delay per log, estimated from the laser odometry's full matches", "",
             f"Settings: {' '.join(settings) or 'defaults'}. Score: mean |wheels − match| heading change (deg).", "",
             "| log | estimate s | relations fit s | score at 0 | best score | full matches | scans | seconds |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        e = r["estimate"]
        lines.append(f"| {r['log']} | {e['delay_s']:.2f} | {r['relations_fit_s']:.2f} | {e['scores_deg'][0]:.3f} "
                     f"| {min(e['scores_deg']):.3f} | {e['matches']} | {e['scans']} | {r['seconds']:.0f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--logs", default="intel,aces,fr079,fr-clinic,mit-csail",
                    help="comma-separated, of " + ", ".join(sorted(LOGS)))
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="a config override (repeatable; needs --out)")
    ap.add_argument("--passes", type=int, default=PASSES, help=f"registration passes (default {PASSES})")
    ap.add_argument("--out", default=None, help="OUT.json / OUT.md (default benchmarks/results/odometry_delay)")
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=args.out is not None)
    logs = slam_logs(args.logs, LOGS)
    config = SemmapConfig().with_overrides(overrides)
    rows = []
    settings = [*args.set, *([f"passes={args.passes}"] if args.passes != PASSES else [])]
    for name in logs:
        t0 = time.perf_counter()
        est = estimate_log_delay(open_events(data_root() / "carmen_slam_benchmark" / LOGS[name]), config,
                                 passes=args.passes)
        rows.append({"log": name, "relations_fit_s": RELATIONS_FIT[name], "estimate": est.model_dump(),
                     "seconds": time.perf_counter() - t0})
        print(f"{name}: estimate {est.delay_s:.2f} s (relations fit {RELATIONS_FIT[name]:.2f}), "
              f"{est.matches} full matches", flush=True)
    out = Path(args.out or ROOT / "benchmarks" / "results" / "odometry_delay")
    write_results(out.with_suffix(".json"), {"settings": settings, "passes": args.passes, "logs": rows}, indent=None)
    text = markdown(rows, settings)
    write_results(out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
