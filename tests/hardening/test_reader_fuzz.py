"""Fuzzing the tour-log and CARMEN readers (hypothesis): every input parses or raises InputError with a location.

Inputs mix valid records, records with one field perturbed (missing, wrong type, NaN, huge), random JSON,
random text and random bytes, so both the happy path and every rejection path are reached. Any other
exception type, or an InputError that does not name the file and a line that exists, fails the test.
"""

from __future__ import annotations

import gzip
import json
import math
import tempfile
import warnings
from pathlib import Path

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from mapping.errors import InputError
from mapping.events import OdometryEvent, ScanEvent
from mapping.io.carmen import read_carmen
from mapping.io.tour_log import read_tour

FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
WORK = Path(tempfile.mkdtemp(prefix="semmap-fuzz-"))

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-(10**30), 10**30),
    st.sampled_from([0.0, 0.5, 1.0, -1.0, 1e308]),
)  # fmt: skip
json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=8)),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=10,
)


def _valid_events(t: float) -> list[dict]:
    return [
        {"t": t, "type": "odometry", "x": 0.1 * t, "y": 0.0, "theta": 0.0},
        {"t": t, "type": "scan", "angle_min": -1.0, "angle_increment": 0.5, "range_min": 0.05, "range_max": 30.0,
         "ranges": [1.0, 2.0, None, 3.0, 1.5]},
        {"t": t, "type": "utterance", "text": "this is the kitchen"},
        {"t": t, "type": "appearance", "source": "laser", "probs": {"room": 0.7, "hallway": 0.2, "open_area": 0.1}},
        {"t": t, "type": "image", "file": "images/missing.png"},
    ]  # fmt: skip


@st.composite
def tour_line(draw: st.DrawFn, t: float) -> bytes:
    kind = draw(st.sampled_from(["valid", "valid", "perturbed", "json", "text", "bytes", "blank"]))
    if kind in ("valid", "perturbed"):
        rec = dict(draw(st.sampled_from(_valid_events(t))))
        if kind == "perturbed":
            key = draw(st.sampled_from(sorted(rec) + ["extra"]))
            if draw(st.booleans()) and key in rec:
                del rec[key]
            else:
                rec[key] = draw(json_values)
        return json.dumps(rec, allow_nan=True).encode()
    if kind == "json":
        return json.dumps(draw(json_values), allow_nan=True).encode()
    if kind == "text":
        return draw(st.text(max_size=40)).replace("\n", " ").encode("utf-8", "surrogatepass")
    if kind == "bytes":
        return draw(st.binary(max_size=40)).replace(b"\n", b" ")
    return b"   "


@st.composite
def tour_file_bytes(draw: st.DrawFn) -> list[bytes]:
    n = draw(st.integers(0, 12))
    times = sorted(draw(st.lists(st.floats(0, 100), min_size=n, max_size=n)))
    if n > 1 and draw(st.booleans()):
        times[draw(st.integers(1, n - 1))] = -1.0  # time going backwards
    return [draw(tour_line(t)) for t in times]


def _check_location(err: InputError, file: Path, n_lines: int) -> None:
    assert err.file == str(file)
    assert 0 <= err.line <= n_lines
    assert str(err).startswith(f"{file}:{err.line}: " if err.line else f"{file}: ")
    assert err.reason


@FUZZ
@given(lines=tour_file_bytes())
def test_tour_log_parses_or_names_file_and_line(lines: list[bytes]) -> None:
    folder = Path(tempfile.mkdtemp(dir=WORK))
    file = folder / "tour.jsonl"
    file.write_bytes(b"\n".join(lines) + b"\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            events = list(read_tour(folder))
        except InputError as err:
            event(f"rejected: {err.field or 'line'}")
            _check_location(err, file, len(lines))
            assert err.line >= 1, "a file that exists is rejected at a line"
            assert lines[err.line - 1].strip(), "a blank line is never the culprit"
            return
        collected: list[InputError] = []
        kept = list(read_tour(folder, errors=collected))
    event("parsed")
    assert [(type(e), e.t) for e in kept] == [(type(e), e.t) for e in events] and not collected
    assert all(math.isfinite(e.t) for e in events)
    assert [e.t for e in events] == sorted(e.t for e in events)


@FUZZ
@given(lines=tour_file_bytes())
def test_tour_log_collect_mode_keeps_every_good_line(lines: list[bytes]) -> None:
    """Collect-all mode: good lines are kept, each bad line named once, nothing raises."""
    folder = Path(tempfile.mkdtemp(dir=WORK))
    file = folder / "tour.jsonl"
    file.write_bytes(b"\n".join(lines) + b"\n")
    collected: list[InputError] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        events = list(read_tour(folder, errors=collected))
    for err in collected:
        _check_location(err, file, len(lines))
    assert len({e.line for e in collected}) == len(collected)
    assert len(events) + len(collected) <= sum(1 for ln in lines if ln.strip())


carmen_tokens = st.one_of(
    st.sampled_from(["0", "1", "-1", "0.5", "180", "nan", "inf", "-inf", "1e400", "x", "", "host", "#"]),
    st.floats(allow_nan=True).map(repr), st.integers(-5, 400).map(str), st.text(max_size=5).map(lambda s: s.replace("\n", "")),
)  # fmt: skip


@st.composite
def carmen_line(draw: st.DrawFn, t: float) -> str:
    kind = draw(st.sampled_from(["FLASER", "ODOM", "ROBOTLASER1", "PARAM", "GARBAGE", "valid_odom", "valid_flaser"]))
    if kind == "valid_odom":
        return f"ODOM {t * 0.1} 0 0 0 0 0 {t:.6f} host {t:.6f}"
    if kind == "valid_flaser":
        n = draw(st.sampled_from([5, 180, 181, 361]))
        return f"FLASER {n} " + " ".join(["1.5"] * n) + f" 0 0 0 0 0 0 {t:.6f} host {t:.6f}"
    head = {"PARAM": "PARAM robot_frontlaser_offset", "GARBAGE": draw(st.text(max_size=8))}.get(kind, kind)
    return " ".join([head, *draw(st.lists(carmen_tokens, max_size=30))]).replace("\n", " ")


@st.composite
def carmen_log(draw: st.DrawFn) -> list[str]:
    n = draw(st.integers(0, 10))
    times = sorted(draw(st.lists(st.floats(0, 100), min_size=n, max_size=n)))
    return [draw(carmen_line(t)) for t in times]


@FUZZ
@given(lines=carmen_log(), gz=st.booleans(), cut=st.integers(0, 200), pose_source=st.sampled_from(["odom", "flaser"]))
def test_carmen_parses_or_names_file_and_line(lines: list[str], gz: bool, cut: int, pose_source: str) -> None:
    text = ("# fuzz\n" + "".join(ln + "\n" for ln in lines)).encode("utf-8", "surrogatepass")
    path = Path(tempfile.mkdtemp(dir=WORK)) / ("run.clf.gz" if gz else "run.clf")
    data = gzip.compress(text) if gz else text
    if gz and cut:
        data = data[: max(1, len(data) - cut)]  # a truncated download
    path.write_bytes(data)
    try:
        events = list(read_carmen(path, pose_source=pose_source))  # type: ignore[arg-type]
    except InputError as err:
        event(f"rejected: {err.field or err.reason[:20]}")
        _check_location(err, path, len(lines) + 2)
        assert err.line >= 1
        return
    event("parsed, with scans" if any(isinstance(e, ScanEvent) for e in events) else "parsed")
    assert all(isinstance(e, OdometryEvent | ScanEvent) for e in events)
    assert all(math.isfinite(e.t) for e in events)
    assert [e.t for e in events] == sorted(e.t for e in events)
