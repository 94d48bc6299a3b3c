"""The consecutive audit (:mod:`benchmarks.mapping.consecutive_audit`) with each log's learned odometry noise
(``nodes.register_learned_noise``, :mod:`mapping.filter.odometry_noise`): the chain alone, plus the robust scale of
the strict matches' residuals over the motion model per axis at the end of the log (issue 18).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.learned_noise_audit --logs fr-clinic,intel \\
        --set nodes.register_learned_noise=relaxed --set nodes.register_odometry_chi2=16.3 ... --out PATH

Takes consecutive_audit's arguments; writes its OUT.json / OUT.md and OUT_noise.json (per log: the scale, the
residuals held, the edges by source), read from the audit's own per-log ``learned_noise`` and ``sources``. The store
learns only with ``nodes.register_learned_noise`` on: with it off a log's entry holds its sources alone.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import benchmarks.mapping.consecutive_audit as consecutive_audit
from benchmarks.provenance import write_results


def main() -> None:
    ap = argparse.ArgumentParser(add_help=False)
    ap.add_argument("--out", default=None)
    out, _ = ap.parse_known_args()
    consecutive_audit.main()
    if out.out is None:
        return
    audit = json.loads(Path(out.out).with_suffix(".json").read_text())
    learned = {}
    for log in audit["logs"]:
        learned[log["log"]] = {**(log["learned_noise"] or {}), "sources": log["sources"]}
        print(f"{log['log']}: learned scale x/y/θ {learned[log['log']].get('scale_x_y_theta')}, "
              f"{learned[log['log']].get('residuals')} strict residuals, sources {log['sources']}", flush=True)
    write_results(Path(out.out).with_name(Path(out.out).name + "_noise.json"), learned)


if __name__ == "__main__":
    main()
