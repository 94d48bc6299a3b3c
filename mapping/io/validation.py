"""``semmap validate``: read any input in collect-all mode and summarise it.

The report holds counts per event type, scans per beam count, the time span, the length of
the odometry path, skipped unknown types, reader warnings, and every bad record as
``file:line: field: reason``. Image events are decoded fully here (the readers only check
that the file exists). Bag frames are written to a temporary folder that is removed after.
"""

from __future__ import annotations

import math
import tempfile
import warnings
from collections import Counter
from collections.abc import Mapping
from pathlib import Path

from pydantic import BaseModel, Field

from mapping.errors import InputError
from mapping.events import ImageEvent, OdometryEvent, ScanEvent
from mapping.io.carmen import PoseSource
from mapping.io.rosbag import BagTopics
from mapping.io.sources import SourceKind, open_events, source_kind
from mapping.io.tour_log import UnknownEventTypeWarning, decode_image


class ValidationReport(BaseModel):
    """What ``semmap validate`` prints (``--json`` prints this model)."""

    path: str
    kind: SourceKind | None = None
    counts: dict[str, int] = Field(default_factory=dict, description="events per type")
    beams: dict[int, int] = Field(default_factory=dict, description="scans per beam count")
    t_start: float | None = None
    t_end: float | None = None
    duration: float = Field(0.0, description="seconds from first to last event")
    odometry_path_length: float = Field(0.0, description="metres along the odometry stream")
    unknown_types: dict[str, int] = Field(default_factory=dict, description="skipped lines per unknown type")
    warnings: list[str] = Field(default_factory=list)
    errors: list[str] = Field(default_factory=list, description="every bad record, file:line: field: reason")

    @property
    def ok(self) -> bool:
        return not self.errors

    @property
    def n_events(self) -> int:
        return sum(self.counts.values())


def validate(
    path: str | Path,
    *,
    pose_source: PoseSource = "odom",
    topics: BagTopics | Mapping[str, str] | None = None,
) -> ValidationReport:
    """Read ``path`` to the end, collecting every bad record instead of stopping at the first."""
    report = ValidationReport(path=str(path))
    errors: list[InputError] = []
    try:
        report.kind = source_kind(path)
    except InputError as err:
        report.errors.append(str(err))
        return report
    counts: Counter[str] = Counter()
    beams: Counter[int] = Counter()
    unknown: Counter[str] = Counter()
    length = 0.0
    last_xy: tuple[float, float] | None = None
    t0: float | None = None
    t1: float | None = None
    with tempfile.TemporaryDirectory(prefix="semmap-validate-") as tmp, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        image_dir = Path(tmp) / "images"
        try:
            for ev in open_events(
                path, pose_source=pose_source, topics=topics, image_dir=image_dir,
                errors=errors, decode_images=True, extract_dir=Path(tmp) / "tour",
            ):  # fmt: skip
                if report.kind == "rosbag" and isinstance(ev, ImageEvent):
                    # Bag frames were written by the reader; decoding them checks the round trip.
                    decode_image(image_dir.parent / ev.file, where=str(path), line=0, name=ev.file)
                counts[ev.type] += 1
                t0 = ev.t if t0 is None else min(t0, ev.t)
                t1 = ev.t if t1 is None else max(t1, ev.t)
                if isinstance(ev, ScanEvent):
                    beams[ev.n_beams] += 1
                elif isinstance(ev, OdometryEvent):
                    if last_xy is not None:
                        length += math.hypot(ev.x - last_xy[0], ev.y - last_xy[1])
                    last_xy = (ev.x, ev.y)
        except InputError as err:  # whole-file problems (unreadable archive, missing tour.jsonl)
            errors.append(err)
        for w in caught:
            if isinstance(w.message, UnknownEventTypeWarning):
                unknown[w.message.kind] += 1
            else:
                report.warnings.append(str(w.message))
    report.counts = dict(sorted(counts.items()))
    report.beams = dict(sorted(beams.items()))
    report.unknown_types = dict(sorted(unknown.items()))
    report.t_start, report.t_end = t0, t1
    report.duration = (t1 - t0) if t0 is not None and t1 is not None else 0.0
    report.odometry_path_length = length
    report.errors = [str(e) for e in errors]
    return report


def beam_summary(beams: Mapping[int, int]) -> str:
    """``"1988 scans of 361 beams"``; several counts joined by commas, most common first."""
    items = sorted(beams.items(), key=lambda kv: (-kv[1], kv[0]))
    return ", ".join(f"{n} scan{'s' if n != 1 else ''} of {b} beams" for b, n in items)


def format_report(report: ValidationReport) -> str:
    """The human-readable summary (errors are printed separately, to stderr)."""
    lines = [f"{report.path} ({report.kind or 'unknown'}): {report.n_events} events"]
    for kind, n in report.counts.items():
        extra = f" ({beam_summary(report.beams)})" if kind == "scan" and report.beams else ""
        lines.append(f"  {kind}: {n}{extra}")
    if report.t_start is not None:
        lines.append(f"  duration: {report.duration:.1f} s (t {report.t_start:.3f} .. {report.t_end:.3f})")
    if report.counts.get("odometry"):
        lines.append(f"  odometry path length: {report.odometry_path_length:.1f} m")
    for kind, n in report.unknown_types.items():
        lines.append(f"  skipped {n} line{'s' if n != 1 else ''} of unknown type {kind!r}")
    for w in report.warnings:
        lines.append(f"  warning: {w}")
    if report.errors:
        lines.append(f"  {len(report.errors)} bad record{'s' if len(report.errors) != 1 else ''}")
    return "\n".join(lines)
