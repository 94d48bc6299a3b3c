"""The speed tour's map hash: is a change behaviour-neutral? (the tour of benchmarks/mapping_speed.py, 10 particles)

Hashes, after ``--nodes`` nodes and again after :meth:`SemanticGraphMapper.finish`, every particle's topology,
estimates, weights, counters and beliefs (category and label distribution of each region) and the exported map
(config included). Two commits that give the same two hashes map the tour the same. ``--observe`` maps with an
:class:`~mapping.trace.EventLog` watching and prints how many events of each kind it saw (the hashes must not move).
``--set SECTION.FIELD=VALUE`` maps with options on (a speed-up of an option's code must keep its hashes too),
``--profile NAME`` with a named profile's (docs/config.md, "Profiles"; the ``--set`` options apply after it).

    OMP_NUM_THREADS=1 SEMMAP_DATA=/work/shared/data .venv/bin/python -m benchmarks.mapping.speed_tour_hash --nodes 300
        [--profile robust] [--set SECTION.FIELD=VALUE ...]
"""

from __future__ import annotations

import argparse
import hashlib
import json
from collections import Counter

import numpy as np

from benchmarks.cli import config_overrides, profile_option
from benchmarks.mapping.speed import make_tour
from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter import match_workers
from mapping.map_export import semantic_map
from mapping.odometry_delay import with_estimated_delay
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import EventLog


def _without_config(doc: object) -> object:
    """``doc`` with every ``config`` object left out (the exported map's provenance copy of the configuration)."""
    if isinstance(doc, dict):
        return {k: _without_config(v) for k, v in doc.items() if k != "config"}
    if isinstance(doc, list):
        return [_without_config(v) for v in doc]
    return doc


def _update(h: hashlib._Hash, mapper: SemanticGraphMapper, *, config: bool = True) -> None:  # type: ignore[name-defined]
    for p in mapper.particles:
        t = p.topology
        h.update(json.dumps([p.id, list(t.region_of), {str(k): list(v) for k, v in sorted(t.members.items())},
                             sorted(map(list, t.accepted)), p.log_weight, p.cumulative, p.edges_tried,
                             p.edges_accepted, p.merges]).encode())
        h.update(np.ascontiguousarray(p.est).tobytes())
        for r in sorted(t.members):
            h.update(np.asarray(p.semantics.category_distribution(r)).tobytes())
            h.update(np.asarray(p.semantics.label_distribution(r)).tobytes())
    exported = semantic_map(mapper, input_digest="sha256:" + "0" * 64)
    if config:
        h.update(exported.model_dump_json().encode())
    else:  # a new option (a new config field at its default) changes the dumped config, not the behaviour
        h.update(json.dumps(_without_config(exported.model_dump(mode="json")), sort_keys=True).encode())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--nodes", type=int, default=300)
    ap.add_argument("--observe", action="store_true", help="map with an EventLog watching")
    ap.add_argument("--behaviour-only", action="store_true",
                    help="leave the exported map's config out of the hash: a commit that only adds config fields "
                    "(options at their defaults) hashes the same")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="map with these options (default: none, the default configuration)")
    profile_option(ap)
    args = ap.parse_args()
    config = SemmapConfig(particles=ParticleConfig(count=10, seed=0)).with_overrides(
        config_overrides(args.set, profile=args.profile))
    tour = make_tour(args.nodes)
    config = with_estimated_delay(config, tour.events)  # nodes.odometry_delay_auto, as mapping.pipeline.map_path
    log = EventLog()
    mapper = SemanticGraphMapper(config, observers=[log] if args.observe else [])
    for ev in tour.events:
        mapper.push(ev)
        if len(mapper.nodes) >= args.nodes:
            break
    h = hashlib.sha256()
    _update(h, mapper, config=not args.behaviour_only)
    before = h.hexdigest()[:8]
    mapper.finish()
    _update(h, mapper, config=not args.behaviour_only)
    match_workers.shutdown()
    out: dict[str, object] = {"nodes": len(mapper.nodes), "hash_before_finish": before,
                              "hash_after_finish": h.hexdigest()[:8], "resamples": mapper.resamples}
    if args.observe:
        out["events"] = dict(Counter(type(e).__name__ for e in log.events))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
