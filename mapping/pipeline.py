"""One call from an input path to a mapped tour: what ``semmap map``, the server and the benchmarks share."""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from mapping.config import SemmapConfig
from mapping.corrections import ReplayNeeded
from mapping.errors import InputError
from mapping.io.rosbag import BagTopics
from mapping.io.sources import PoseSource, open_events, source_kind
from mapping.odometry_delay import with_estimated_delay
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
    topics: BagTopics | Mapping[str, str] | None = None,
    bad_frames: list[InputError] | None = None,
) -> tuple[SemanticGraphMapper, str]:
    """Map every event of ``path``; returns the mapper (after :meth:`~SemanticGraphMapper.finish`) and the input digest.
    ``observers`` watch each step (:mod:`mapping.trace`). A bag's camera frames are written to a temporary folder the
    camera classifier reads while mapping; ``bad_frames`` (a list) collects the frames skipped because they do not
    decode (else the first one stops the run)."""
    config = config or SemmapConfig()
    if config.nodes.odometry_delay_auto:  # one pass over the log (the laser odometry alone) finds its delay first
        config = with_estimated_delay(config, open_events(path, pose_source=pose_source, topics=topics))
    with tempfile.TemporaryDirectory(prefix="semmap-frames-") as tmp:
        image_dir = None
        if source_kind(path) == "rosbag":
            image_dir = Path(tmp) / "images"
            sem = config.semantics.model_copy(update={"image_dir": tmp})
            config = config.model_copy(update={"semantics": sem})
        withdrawn: frozenset[int] = frozenset()
        while True:
            mapper = SemanticGraphMapper(config, observers=observers, withdrawn_corrections=withdrawn)
            try:
                for event in open_events(path, pose_source=pose_source, topics=topics, image_dir=image_dir,
                                         bad_frames=bad_frames):
                    if mapper.push(event) and progress is not None:
                        progress(mapper)
            except ReplayNeeded as undone:  # the log undoes a correction: map it again without (mapping.corrections)
                withdrawn |= {undone.index}
                if bad_frames is not None:
                    bad_frames.clear()
                continue
            break
        mapper.finish()
    return mapper, input_digest(input_files(path))
