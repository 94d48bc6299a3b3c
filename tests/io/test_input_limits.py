"""The input caps of ``mapping/io/limits.py`` (docs/io.md, Limits): each refusal names the file, line and field.

Every reader goes through the event models (``mapping/events.py``) and ``bounded_lines``, so one file of each
kind is enough per cap; the server routes are covered in ``tests/hardening/test_input_caps.py``.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

from mapping.errors import InputError
from mapping.events import ScanEvent
from mapping.io.archive import extract_archive
from mapping.io.carmen import read_carmen
from mapping.io.limits import (
    MAX_LINE_BYTES, MAX_RANGES_PER_SCAN, MAX_T, MAX_UNPACK_RATIO, MAX_UTTERANCE_CHARS, MIN_UNPACKED_CAP, unpacked_cap,
)  # fmt: skip
from mapping.io.tour_log import read_tour
from mapping.io.tour_writer import write_tour

ODOM = {"t": 1.0, "type": "odometry", "x": 0, "y": 0, "theta": 0}
T_REASON = "is outside -7258118400..7258118400 (seconds; Unix time of 2200-01-01 at most)"


def _tour(folder: Path, lines: list[str | bytes]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    data = b"".join((ln if isinstance(ln, bytes) else ln.encode()) + b"\n" for ln in lines)
    (folder / "tour.jsonl").write_bytes(data)
    return folder / "tour.jsonl"


def _refusal(read) -> str:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError) as info:
        list(read())
    return str(info.value)


def test_utterance_length(tmp_path: Path) -> None:
    ok = {"t": 1.0, "type": "utterance", "text": "é" * MAX_UTTERANCE_CHARS}
    f = _tour(tmp_path / "t", [json.dumps(ODOM), json.dumps(ok), json.dumps({**ok, "text": ok["text"] + "x"})])
    assert _refusal(lambda: read_tour(f)) == f"{f}:3: text: String should have at most 2000 characters"
    errors: list[InputError] = []
    kept = list(read_tour(f, errors=errors))
    assert [type(e).__name__ for e in kept] == ["OdometryEvent", "UtteranceEvent"] and len(errors) == 1


@pytest.mark.parametrize("t", [1e308, MAX_T + 1.0, -1e308])
def test_timestamps_are_bounded(tmp_path: Path, t: float) -> None:
    f = _tour(tmp_path / "t", [json.dumps(ODOM), json.dumps({**ODOM, "t": t})])
    assert _refusal(lambda: read_tour(f)) == f"{f}:2: t: {t!r} {T_REASON}"


def test_timestamp_bounds_hold_real_stamps(tmp_path: Path) -> None:
    # A negative stamp of a real log (Radish freiburg-101-corrected), a ROS stamp of today and the bound itself
    # are read; CARMEN names its own field.
    stamps = [-2.88423, 1.7e9, MAX_T]
    f = _tour(tmp_path / "t", [json.dumps({**ODOM, "t": t}) for t in stamps])
    assert [e.t for e in read_tour(f)] == stamps
    log = tmp_path / "a.clf"
    log.write_text("ODOM 0 0 0 0 0 0 1.0 h 1.0\nODOM 0 0 0 0 0 0 1e300 h 1.0\n")
    assert _refusal(lambda: read_carmen(log)) == f"{log}:2: ipc_timestamp: 1e+300 {T_REASON}"


def test_ranges_per_scan(tmp_path: Path) -> None:
    scan = {"t": 1.0, "type": "scan", "angle_min": -1.0, "angle_increment": 1e-5, "range_min": 0.0,
            "range_max": 10.0, "ranges": [1.0] * (MAX_RANGES_PER_SCAN + 1)}  # fmt: skip
    f = _tour(tmp_path / "t", [json.dumps(scan)])
    assert _refusal(lambda: read_tour(f)) == f"{f}:1: ranges: 100001 ranges, more than 100000 per scan"
    log = tmp_path / "a.clf"
    n = MAX_RANGES_PER_SCAN + 1
    log.write_text(f"FLASER {n} " + "1 " * n + "0 0 0 0 0 0 1.0 h 1.0\n")
    assert _refusal(lambda: read_carmen(log)) == f"{log}:1: ranges: 100001 ranges, more than 100000 per scan"


def test_the_largest_legal_scan_fits_in_one_line(tmp_path: Path) -> None:
    """The caps agree: a scan of the most ranges, each the longest float text, is one line under the line cap."""
    ranges = np.full(MAX_RANGES_PER_SCAN, -1.2345678901234567e-300)
    scan = ScanEvent(t=MAX_T, angle_min=-3.0, angle_increment=-1.2345678901234567e-300, range_min=0.0,
                     range_max=1.2345678901234567e300, ranges=ranges, laser_pose=(-1.2345678901234567e-300,) * 3)  # fmt: skip
    write_tour(tmp_path / "t", [scan])
    size = (tmp_path / "t" / "tour.jsonl").stat().st_size
    assert size < MAX_LINE_BYTES
    assert [e.n_beams for e in read_tour(tmp_path / "t")] == [MAX_RANGES_PER_SCAN]


def test_a_line_past_the_cap_is_named_and_skipped_in_collect_mode(tmp_path: Path) -> None:
    long = b'{"t": 1, "type": "utterance", "text": "' + b"a" * MAX_LINE_BYTES + b'"}'
    f = _tour(tmp_path / "t", [json.dumps(ODOM).encode(), long, json.dumps({**ODOM, "t": 2.0}).encode()])
    assert _refusal(lambda: read_tour(f)) == f"{f}:2: line longer than 4194304 bytes"
    errors: list[InputError] = []
    assert [e.t for e in read_tour(f, errors=errors)] == [1.0, 2.0]
    assert [str(e) for e in errors] == [f"{f}:2: line longer than 4194304 bytes"]
    # The same file without its last newline, and a CARMEN line past the cap.
    f.write_bytes(json.dumps(ODOM).encode() + b"\n" + long)
    assert _refusal(lambda: read_tour(f)) == f"{f}:2: line longer than 4194304 bytes"
    log = tmp_path / "a.clf"
    log.write_bytes(b"ODOM 0 0 0 0 0 0 1.0 h 1.0\nFLASER 3 " + b"1 " * (MAX_LINE_BYTES // 2) + b"\n")
    assert _refusal(lambda: read_carmen(log)) == f"{log}:2: line longer than 4194304 bytes"


def test_binary_garbage_is_not_a_carmen_log(tmp_path: Path) -> None:
    log = tmp_path / "photo.clf"
    log.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8)))
    reason = "not a CARMEN log: binary data at column 1, and no line is a FLASER, ROBOTLASER1 or ODOM message"
    assert _refusal(lambda: read_carmen(log)) == f"{log}:1: {reason}"
    errors: list[InputError] = []
    assert list(read_carmen(log, errors=errors)) == [] and [str(e) for e in errors] == [f"{log}:1: {reason}"]
    text = tmp_path / "notes.log"
    text.write_text("# a comment\nhello world\nmore words\n")
    assert _refusal(lambda: read_carmen(text)) == (
        f"{text}:2: not a CARMEN log: no line is a FLASER, ROBOTLASER1 or ODOM message (this line starts with 'hello')"
    )
    # An empty log, or one of comments and messages this reader skips, stays an empty stream.
    empty = tmp_path / "empty.clf"
    empty.write_text("# nothing yet\nTRUEPOS 0 0 0 1.0 h 1.0\n")
    assert list(read_carmen(empty)) == []


def test_unpacked_size_is_capped_relative_to_the_archive(tmp_path: Path) -> None:
    assert unpacked_cap(1) == MIN_UNPACKED_CAP and unpacked_cap(10**9) == 4 * 1024**3
    assert unpacked_cap(10**6) == MAX_UNPACK_RATIO * 10**6
    z = tmp_path / "bomb.zip"
    with zipfile.ZipFile(z, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("tour/tour.jsonl", json.dumps(ODOM) + "\n")
        zf.writestr("tour/noise.bin", os.urandom(512 * 1024), compress_type=zipfile.ZIP_STORED)
        with zf.open("tour/zeros.bin", "w", force_zip64=True) as fh:
            for _ in range(160):
                fh.write(bytes(1024**2))
    size = z.stat().st_size
    assert size < 1024**2  # under 1 MiB, would unpack to 160.5 MiB
    cap = MAX_UNPACK_RATIO * size
    assert _refusal(lambda: [extract_archive(z, tmp_path / "x")]) == (
        f"{z}: tour/zeros.bin: unpacked size exceeds {cap} bytes (the cap for an archive of this size)"
    )
    assert not (tmp_path / "x" / "tour").exists()
    # The absolute cap still applies to a large archive.
    assert _refusal(lambda: [extract_archive(z, tmp_path / "y", max_bytes=1000)]) == (
        f"{z}: tour/noise.bin: unpacked size exceeds 1000 bytes (the cap for an archive of this size)"
    )
