"""Reading speed of the input readers on the real logs, and of a tour folder written from the largest bag.

Run: ``python -m benchmarks.mapping.io_read_speed`` (writes ``benchmarks/results/io_read_speed.json``
and ``.md``). Real data from ``$SEMMAP_DATA`` or ``../shared/data``; missing files are skipped.
Times are the best of ``REPEATS`` full reads (events materialised), on this machine.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

from benchmarks.data import data_root
from benchmarks.provenance import write_results
from mapping.io.sources import open_events
from mapping.io.tour_writer import write_tour

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "benchmarks" / "results"
REPEATS = 3


def _data() -> Path:
    return data_root()


def _time(path: Path, **kw: object) -> tuple[float, int]:
    best, n = float("inf"), 0
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            n = sum(1 for _ in open_events(path, **kw))  # type: ignore[arg-type]
        best = min(best, time.perf_counter() - t0)
    return best, n


def main() -> None:
    data = _data()
    jobs = [
        ("mit-csail.clf", data / "carmen_slam_benchmark/logs/mit-csail.clf", {}),
        ("intel-corrected.log.gz (flaser)", data / "radish_corrected_logs/intel-corrected.log.gz", {"pose_source": "flaser"}),
        ("freiburg-079-corrected.log.gz", data / "radish_corrected_logs/freiburg-079-corrected.log.gz", {}),
        ("intel.sort.bag", data / "carmen_slam_benchmark/rosbag/intel.sort.bag", {}),
        ("fr079.sort.bag", data / "carmen_slam_benchmark/rosbag/fr079.sort.bag", {}),
        ("fr-clinic_robotlaser.sort.bag", data / "carmen_slam_benchmark/rosbag/fr-clinic_robotlaser.sort.bag", {}),
    ]
    rows = []
    for name, path, kw in jobs:
        if not path.exists():
            continue
        sec, n = _time(path, **kw)
        rows.append({"input": name, "events": n, "seconds": round(sec, 3), "events_per_s": round(n / sec)})
        print(rows[-1])
    bag = data / "carmen_slam_benchmark/rosbag/intel.sort.bag"
    if bag.exists():
        with tempfile.TemporaryDirectory() as tmp:
            tour = write_tour(Path(tmp) / "intel_tour", open_events(bag))
            sec, n = _time(tour)
            size = (tour / "tour.jsonl").stat().st_size
        rows.append({"input": f"tour.jsonl from intel.sort.bag ({size / 1e6:.1f} MB)", "events": n,
                     "seconds": round(sec, 3), "events_per_s": round(n / sec)})  # fmt: skip
        print(rows[-1])
    OUT.mkdir(parents=True, exist_ok=True)
    write_results(OUT / "io_read_speed.json", rows, indent=2)
    md = ["# Reader speed (best of 3 full reads)", "", "| input | events | seconds | events/s |", "|---|---|---|---|"]
    md += [f"| {r['input']} | {r['events']} | {r['seconds']} | {r['events_per_s']} |" for r in rows]
    write_results(OUT / "io_read_speed.md", "\n".join(md) + "\n")


if __name__ == "__main__":
    # No options: --help prints what the benchmark does and writes.
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
