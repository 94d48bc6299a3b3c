"""One timed mapping run of whichever ``mapping`` package is first on ``PYTHONPATH``: the child of
:mod:`benchmarks.mapping.baseline_speed`.

    PYTHONPATH=TREE python -P benchmarks/mapping/tree_speed_child.py --input PATH --nodes N [--particles 10]
        [--set SECTION.FIELD=VALUE ...]

Run by path with ``-P`` (the script's folder is not put on ``sys.path``) and ``cwd`` = ``PYTHONPATH`` = a tree,
so the same file maps with the current tree or with an older commit's ``git archive``. It therefore imports
nothing from ``benchmarks`` (an old tree has its own) and only the entry points every tree since the filing of
issue 18 has: :func:`mapping.io.sources.open_events`, :class:`mapping.config.SemmapConfig` and
:class:`mapping.semantic_graph.SemanticGraphMapper` (``push``, ``nodes``), as that tree's
``benchmarks/mapping/speed.py`` and ``semmap map`` use them. ``--set`` needs ``SemmapConfig.with_overrides``
(the current tree).

Timed: the pushes up to the N-th node (``--nodes 0``: every event, ``finish()`` excluded), the events read
beforehand. CPU = this process plus its child processes (the region-match workers) over those pushes. With
``nodes.odometry_delay_auto`` (a tree that has :mod:`mapping.odometry_delay`) the delay pre-pass runs on all the
events before the timed pushes and its CPU seconds are reported apart, as ``benchmarks.mapping.paired_speed``
does. Prints one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import time
from pathlib import Path


def _stat_cpu(stat: str) -> float:
    """utime + stime (seconds) of a ``/proc/PID/stat`` line."""
    fields = stat.rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def children_cpu() -> dict[int, float]:
    """CPU seconds of every live child process of this one (Linux ``/proc``; empty elsewhere)."""
    me = os.getpid()
    out: dict[int, float] = {}
    for entry in Path("/proc").iterdir() if Path("/proc").is_dir() else []:
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == me:
            out[int(entry.name)] = _stat_cpu(stat)
    return out


def _overrides(items: list[str]) -> dict[str, object]:
    out: dict[str, object] = {}
    for item in items:
        key, _, value = item.partition("=")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def run(path: str, nodes: int, particles: int, sets: list[str]) -> dict[str, object]:
    import mapping
    from mapping.config import SemmapConfig
    from mapping.io.sources import open_events
    from mapping.semantic_graph import SemanticGraphMapper

    load_before = os.getloadavg()
    events = list(open_events(path))
    config = SemmapConfig()
    config = config.model_copy(update={"particles": config.particles.model_copy(update={"count": particles, "seed": 0})})
    if sets:
        config = config.with_overrides(_overrides(sets))
    delay_cpu = None
    nodes_config = config.nodes
    if getattr(nodes_config, "odometry_delay_auto", False):
        from mapping.odometry_delay import with_estimated_delay

        c0 = time.process_time()
        config = with_estimated_delay(config, events)
        delay_cpu = round(time.process_time() - c0, 2)
    mapper = SemanticGraphMapper(config)
    kids0 = children_cpu()
    cpu0, t0 = time.process_time(), time.perf_counter()
    pushed = 0
    last_t = None
    for ev in events:
        mapper.push(ev)
        pushed += 1
        last_t = ev.t
        if nodes and len(mapper.nodes) >= nodes:
            break
    wall = time.perf_counter() - t0
    kids1 = children_cpu()
    cpu = time.process_time() - cpu0 + sum(v - kids0.get(pid, 0.0) for pid, v in kids1.items())
    n = max(len(mapper.nodes), 1)
    return {
        "tree": str(Path(mapping.__file__).resolve().parent.parent),
        "input": path,
        "sets": sets,
        "nodes": len(mapper.nodes),
        "events_pushed": pushed,
        "last_t": last_t,
        "ms_per_node": round(1000 * wall / n, 2),
        "cpu_ms_per_node": round(1000 * cpu / n, 2),
        "child_processes": len(kids1),
        "delay_s": getattr(config.nodes, "odometry_delay_s", None),
        "delay_estimate_cpu_s": delay_cpu,
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "regions_ml": len(mapper.ml_particle().topology.members),
        "load_before": [round(x, 2) for x in load_before],
        "load_after": [round(x, 2) for x in os.getloadavg()],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--input", required=True, help="a tour folder, CARMEN log or bag")
    ap.add_argument("--nodes", type=int, default=0, help="stop after this many nodes (0: every event)")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE")
    args = ap.parse_args()
    print(json.dumps(run(args.input, args.nodes, args.particles, args.set)), flush=True)


if __name__ == "__main__":
    main()
