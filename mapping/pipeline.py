"""One call from an input path to a mapped tour: what ``semmap map``, the server and the benchmarks share."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from mapping.config import SemmapConfig
from mapping.io.sources import PoseSource, open_events
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantic_map import input_digest
from mapping.trace import MapperObserver


def input_files(path: str | Path) -> list[Path]:
    """The files whose bytes identify an input (``provenance.input``): a tour's ``tour.jsonl``, a bag folder's files."""
    p = Path(path)
    if p.is_dir():
        tour = p / "tour.jsonl"
        return [tour] if tour.is_file() else sorted(f for f in p.rglob("*") if f.is_file())
    return [p]


def map_path(
    path: str | Path,
    *,
    config: SemmapConfig | None = None,
    pose_source: PoseSource = "odom",
    progress: Callable[[SemanticGraphMapper], None] | None = None,
    observers: Sequence[MapperObserver] = (),
) -> tuple[SemanticGraphMapper, str]:
    """Map every event of ``path``; returns the mapper (after :meth:`~SemanticGraphMapper.finish`) and the input digest.
    ``observers`` watch each step (:mod:`mapping.trace`)."""
    mapper = SemanticGraphMapper(config, observers=observers)
    for event in open_events(path, pose_source=pose_source):
        if mapper.push(event) and progress is not None:
            progress(mapper)
    mapper.finish()
    return mapper, input_digest(input_files(path))
