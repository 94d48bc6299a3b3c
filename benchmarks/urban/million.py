"""City-scale community clustering through the engine: 10^6 synthetic descriptors on a 2-worker Dask cluster.

    python -m benchmarks.urban.million [--frames 1000000] [--dim 64] [--workers 2]

Synthetic set: a drive through ``areas`` districts, each visited several times in runs of 200 frames; a frame
is its district's centre plus its street's offset plus noise (non-negative, like D_v). Stages: the candidate
graph in blocks on the workers (faiss IVF: sqrt(N) lists, nprobe 12, trained once on the client and broadcast;
plus the temporal window) via :func:`mapping.batch.communities.blocked_knn_graph`, then Leiden (igraph, one
seed, gamma = 1) on the client. Peak memory per worker is the maximum RSS sampled every 0.2 s with psutil.
Writes benchmarks/results/urban_million.{json,md}.
"""

from __future__ import annotations

import argparse
import resource
import threading
import time
from pathlib import Path

import numpy as np

from benchmarks.provenance import write_results
from mapping.batch.communities import blocked_knn_graph
from mapping.batch.engine import engine_client
from mapping.config import DistributedConfig
from mapping.urban.communities import best_partition
from mapping.urban.evaluation import per_area_accuracy
from mapping.urban.similarity import prepare

ROOT = Path(__file__).resolve().parents[2]

RESULTS = ROOT / "benchmarks" / "results"


def synthetic(n: int, d: int, areas: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    centres = rng.random((areas, d)).astype(np.float32) * 3
    runs = -(-n // 200)
    area_of_run = rng.integers(0, areas, runs)
    street = rng.normal(0, 0.15, (runs, d)).astype(np.float32)
    truth = np.repeat(area_of_run, 200)[:n]
    x = np.empty((n, d), np.float32)
    for s in range(0, n, 100_000):  # chunked: the noise of 10^6 x 64 at once would double the peak
        e = min(n, s + 100_000)
        r = np.arange(s, e) // 200
        x[s:e] = np.abs(centres[area_of_run[r]] + street[r] + rng.normal(0, 0.5, (e - s, d)).astype(np.float32))
    return x, truth


class PeakSampler:
    """Maximum RSS of the given processes, sampled in a thread."""

    def __init__(self, pids: dict[str, int]) -> None:
        import psutil

        self.procs = {k: psutil.Process(p) for k, p in pids.items()}
        self.peak = {k: 0 for k in pids}
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            for k, p in self.procs.items():
                try:
                    self.peak[k] = max(self.peak[k], p.memory_info().rss)
                except Exception:  # noqa: BLE001 - a worker restarting is reported by the engine
                    pass
            time.sleep(0.2)

    def stop(self) -> dict[str, float]:
        self._stop.set()
        self._t.join()
        return {k: round(v / 2**30, 2) for k, v in self.peak.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=1_000_000)
    ap.add_argument("--dim", type=int, default=64)
    ap.add_argument("--areas", type=int, default=40)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--block", type=int, default=50_000)
    ap.add_argument("--out", default="urban_million")
    args = ap.parse_args()
    t0 = time.perf_counter()
    x, truth = synthetic(args.frames, args.dim, args.areas, seed=0)
    x = prepare(x, "l2")
    t_data = time.perf_counter() - t0
    with engine_client(DistributedConfig(workers=args.workers, memory_limit="8GiB")) as client:
        pids = client.run(lambda: __import__("os").getpid())
        sampler = PeakSampler({f"worker{i}": p for i, p in enumerate(pids.values())})
        t1 = time.perf_counter()
        graph = blocked_knn_graph(x, "l2", client=client, k=15, window=8, exact_max=20_000, seed=0, block=args.block)
        t_graph = time.perf_counter() - t1
        peaks = sampler.stop()
    t2 = time.perf_counter()
    g = graph.to_igraph()
    part = best_partition(g, algorithm="leiden", implementation="igraph", resolution=1.0, seed=0, n_seeds=1)
    t_comm = time.perf_counter() - t2
    acc = per_area_accuracy(truth.tolist(), part.membership.tolist()).summary()
    result = {
        "frames": args.frames, "dim": args.dim, "areas": args.areas, "workers": args.workers, "block": args.block,
        "edges": int(len(graph.edges)), "data_s": round(t_data, 1), "graph_s": round(t_graph, 1),
        "leiden_s": round(t_comm, 1), "total_s": round(time.perf_counter() - t0, 1),
        "peak_rss_gib_per_worker": peaks,
        "client_peak_rss_gib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20, 2),
        "communities": part.n_communities, "modularity": round(part.modularity, 4), "accuracy": acc,
    }  # fmt: skip
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_results(RESULTS / f"{args.out}.json", result, indent=2)
    md = [
        f"# Community clustering of {args.frames:,} synthetic frames (d={args.dim}) on {args.workers} Dask workers",
        "",
        "| stage | where | wall (s) |",
        "|---|---|---|",
        f"| synthetic descriptors | client | {result['data_s']} |",
        f"| candidate graph (IVF blocks of {args.block:,} + window 8, k=15) | workers | {result['graph_s']} |",
        f"| Leiden, igraph, gamma 1, one seed | client | {result['leiden_s']} |",
        "",
        f"{result['edges']:,} edges; {part.n_communities} communities, modularity {result['modularity']}; "
        f"peak RSS per worker {peaks} GiB, client {result['client_peak_rss_gib']} GiB.",
        f"Mean per-area accuracy against the synthetic districts: {acc['mean_per_area']} ({args.areas} districts).",
    ]
    write_results(RESULTS / f"{args.out}.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
