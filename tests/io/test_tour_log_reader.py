"""Tour-folder reader: the malformed-input corpus (exact messages), both error modes, images, round trip."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from mapping.errors import InputError
from mapping.events import (
    AppearanceEvent,
    ImageEvent,
    OdometryEvent,
    ScanEvent,
    UtteranceEvent,
    WithdrawEvent,
)
from mapping.io.tour_log import UnknownEventTypeWarning, read_tour
from mapping.io.tour_writer import write_tour

ODOM = '{"t": 1, "type": "odometry", "x": 0, "y": 0, "theta": 0}'
SCAN = '{"t": 1, "type": "scan", "angle_min": -1.5, "angle_increment": 1.5, "range_min": 0, "range_max": 10'

# (name, bad line, expected "field: reason" after "tour.jsonl:2: ") — line 1 is always a good odometry line.
CORPUS = [
    ("broken_json", '{"t": 2, "type": "odometry", "x": 0', "not valid JSON (Expecting ',' delimiter at column 36)"),
    ("missing_field", '{"t": 2, "type": "odometry", "x": 0, "y": 0}', "theta: missing"),
    ("nan_pose", '{"t": 2, "type": "odometry", "x": NaN, "y": 0, "theta": 0}', "x: Input should be a finite number"),
    ("infinite_time", '{"t": Infinity, "type": "odometry", "x": 0, "y": 0, "theta": 0}', "t: Input should be a finite number"),
    ("missing_time", '{"type": "odometry", "x": 0, "y": 0, "theta": 0}', "t: missing"),
    ("time_reversal", '{"t": 0.5, "type": "odometry", "x": 0, "y": 0, "theta": 0}', "t: time goes backwards (0.5 < 1.0 at line 1)"),
    ("non_object_line", "[1, 2]", "expected a JSON object, got list"),
    ("bad_type_of_field", '{"t": 2, "type": "odometry", "x": "east", "y": 0, "theta": 0}',
     "x: Input should be a valid number, unable to parse string as a number"),
    ("missing_type", '{"t": 2}', "type: missing"),
    ("type_not_string", '{"t": 2, "type": 3}', "type: must be a string, got int"),
    ("beams_vs_angle_max", SCAN + ', "angle_max": 1.5, "ranges": [1, 2]}',
     "ranges: 2 ranges do not match angle_min..angle_max (-1.5..1.5 by 1.5 gives 3)"),
    ("laser_pose_short", SCAN + ', "ranges": [1, 2, 3], "laser_pose": [0, 0]}', "laser_pose[2]: missing"),
    ("laser_pose_not_list", SCAN + ', "ranges": [1], "laser_pose": "front"}', "laser_pose: Input should be a valid tuple"),
    ("laser_pose_nan", SCAN + ', "ranges": [1], "laser_pose": [0, NaN, 0]}', "laser_pose[1]: Input should be a finite number"),
    ("empty_ranges", SCAN + ', "ranges": []}', "ranges: is empty"),
    ("range_not_number", SCAN + ', "ranges": [1, "far"]}', "ranges: item 1 is str, not a number or null"),
    ("range_nan", SCAN + ', "ranges": [1, NaN]}', "ranges: item 1 is NaN (use null or Infinity for no return)"),
    ("ranges_not_list", SCAN + ', "ranges": 5}', "ranges: must be a list of numbers (null or Infinity for no return)"),
    ("zero_increment", SCAN.replace('"angle_increment": 1.5', '"angle_increment": 0') + ', "ranges": [1]}',
     "angle_increment: must not be 0"),
    ("range_max_not_positive", SCAN.replace('"range_max": 10', '"range_max": 0') + ', "ranges": [1]}',
     "range_max: Input should be greater than 0"),
    ("appearance_bad_source", '{"t": 2, "type": "appearance", "source": "lidar", "probs": {"room": 1}}',
     "source: Input should be 'laser' or 'camera'"),
    ("appearance_negative_prob", '{"t": 2, "type": "appearance", "source": "laser", "probs": {"room": -1}}',
     "probs.room: Input should be greater than or equal to 0"),
    ("empty_utterance", '{"t": 2, "type": "utterance", "text": ""}', "text: String should have at least 1 character"),
    ("withdraw_negative", '{"t": 2, "type": "withdraw", "utterance": -1}', "utterance: Input should be greater than or equal to 0"),
    ("withdraw_not_integer", '{"t": 2, "type": "withdraw", "utterance": "first"}', "utterance: Input should be a valid integer"),
    ("image_without_file", '{"t": 2, "type": "image"}', "file: missing"),
    ("image_missing", '{"t": 2, "type": "image", "file": "images/nope.png"}', "file: images/nope.png does not exist"),
    ("image_escaping", '{"t": 2, "type": "image", "file": "../outside.png"}',
     "file: '../outside.png' is not a path inside the tour folder"),
    ("image_absolute", '{"t": 2, "type": "image", "file": "/etc/hosts"}',
     "file: '/etc/hosts' is not a path inside the tour folder"),
]  # fmt: skip


def _tour(tmp_path: Path, *lines: str) -> Path:
    folder = tmp_path / "tour"
    folder.mkdir(exist_ok=True)
    (folder / "tour.jsonl").write_text("".join(line + "\n" for line in lines))
    return folder


def test_corpus_is_large_enough() -> None:
    assert len(CORPUS) >= 20
    assert len({name for name, _, _ in CORPUS}) == len(CORPUS)


@pytest.mark.parametrize(("name", "line", "expected"), CORPUS, ids=[c[0] for c in CORPUS])
def test_fail_fast_names_file_line_field(tmp_path: Path, name: str, line: str, expected: str) -> None:
    folder = _tour(tmp_path, ODOM, line)
    got: list[object] = []
    with pytest.raises(InputError) as info:
        for ev in read_tour(folder):
            got.append(ev)
    assert str(info.value) == f"{folder / 'tour.jsonl'}:2: {expected}"
    assert info.value.line == 2
    # The good line before the bad one was yielded and stays valid.
    assert len(got) == 1 and isinstance(got[0], OdometryEvent)


def test_collect_all_reports_every_bad_line_and_keeps_good_ones(tmp_path: Path) -> None:
    lines = [ODOM]
    for _, bad, _ in CORPUS:
        lines += [bad, '{"t": 1, "type": "utterance", "text": "this is the kitchen"}']
    folder = _tour(tmp_path, *lines)
    errors: list[InputError] = []
    events = list(read_tour(folder, errors=errors))
    where = folder / "tour.jsonl"
    # The time check compares with the last good line, here the filler just before the bad one.
    expected = [f"{where}:{2 + 2 * i}: " + exp.replace("at line 1)", f"at line {1 + 2 * i})")
                for i, (_, _, exp) in enumerate(CORPUS)]  # fmt: skip
    assert [str(e) for e in errors] == expected
    assert len(events) == 1 + len(CORPUS)
    assert all(isinstance(e, UtteranceEvent) for e in events[1:])


def test_invalid_utf8_line(tmp_path: Path) -> None:
    folder = _tour(tmp_path, ODOM)
    with (folder / "tour.jsonl").open("ab") as fh:
        fh.write(b'{"t": 2, "type": "utterance", "text": "caf\xe9"}\n')
    errors: list[InputError] = []
    assert len(list(read_tour(folder, errors=errors))) == 1
    assert [str(e) for e in errors] == [f"{folder / 'tour.jsonl'}:2: not valid UTF-8 (byte 0xe9 at column 43)"]


def test_unknown_type_is_skipped_with_warning(tmp_path: Path) -> None:
    folder = _tour(tmp_path, ODOM, '{"t": 2, "type": "imu", "wz": 0.1}', ODOM.replace('"t": 1', '"t": 3'))
    with pytest.warns(UnknownEventTypeWarning, match=r"tour.jsonl:2: type: unknown type 'imu' skipped"):
        events = list(read_tour(folder))
    assert [e.t for e in events] == [1.0, 3.0]


def test_equal_times_are_allowed_and_blank_lines_ignored(tmp_path: Path) -> None:
    folder = _tour(tmp_path, ODOM, "", ODOM, "   ")
    assert [e.t for e in read_tour(folder)] == [1.0, 1.0]


def test_time_reversal_in_collect_mode_compares_with_last_good_line(tmp_path: Path) -> None:
    lines = [ODOM.replace('"t": 1', f'"t": {t}') for t in (1, 3, 2, 4)]
    folder = _tour(tmp_path, *lines)
    errors: list[InputError] = []
    assert [e.t for e in read_tour(folder, errors=errors)] == [1.0, 3.0, 4.0]
    assert [str(e) for e in errors] == [f"{folder / 'tour.jsonl'}:3: t: time goes backwards (2.0 < 3.0 at line 2)"]


def test_missing_tour_file(tmp_path: Path) -> None:
    with pytest.raises(InputError) as info:
        list(read_tour(tmp_path))
    assert str(info.value) == f"{tmp_path / 'tour.jsonl'}: no tour.jsonl in the tour folder"


def test_unreadable_image_is_rejected_by_its_header(tmp_path: Path) -> None:
    folder = _tour(tmp_path, '{"t": 1, "type": "image", "file": "images/good.png"}',
                   '{"t": 2, "type": "image", "file": "images/bad.png"}')  # fmt: skip
    (folder / "images").mkdir()
    Image.fromarray(np.zeros((4, 5, 3), dtype=np.uint8)).save(folder / "images" / "good.png")
    (folder / "images" / "bad.png").write_bytes(b"\x89PNG\r\n\x1a\n not really a png")
    expected = f"{folder / 'tour.jsonl'}:2: file: images/bad.png does not decode as an image (cannot identify image file)"
    for full in (False, True):
        got: list[object] = []
        with pytest.raises(InputError) as info:
            got.extend(read_tour(folder, decode_images=full))
        assert str(info.value) == expected
        assert [e.file for e in got] == ["images/good.png"]  # type: ignore[attr-defined]


def test_truncated_png_passes_lazy_check_fails_full_decode(tmp_path: Path) -> None:
    folder = _tour(tmp_path, '{"t": 1, "type": "image", "file": "images/cut.png"}')
    (folder / "images").mkdir()
    Image.fromarray(np.arange(3000, dtype=np.uint8).reshape(30, 100)).save(folder / "images" / "full.png")
    data = (folder / "images" / "full.png").read_bytes()
    (folder / "images" / "cut.png").write_bytes(data[: len(data) // 2])
    assert len(list(read_tour(folder))) == 1  # the header is intact
    with pytest.raises(InputError) as info:
        list(read_tour(folder, decode_images=True))
    assert str(info.value).startswith(f"{folder / 'tour.jsonl'}:1: file: images/cut.png does not decode as an image (")


def test_image_of_other_format_is_rejected(tmp_path: Path) -> None:
    folder = _tour(tmp_path, '{"t": 1, "type": "image", "file": "images/a.gif"}')
    (folder / "images").mkdir()
    Image.fromarray(np.zeros((2, 2), dtype=np.uint8)).save(folder / "images" / "a.gif")
    with pytest.raises(InputError) as info:
        list(read_tour(folder))
    assert str(info.value) == f"{folder / 'tour.jsonl'}:1: file: images/a.gif is GIF, not PNG or JPEG"


def test_image_symlink_out_of_folder_is_rejected(tmp_path: Path) -> None:
    folder = _tour(tmp_path, '{"t": 1, "type": "image", "file": "images/link.png"}')
    (folder / "images").mkdir()
    Image.fromarray(np.zeros((2, 2), dtype=np.uint8)).save(tmp_path / "secret.png")
    (folder / "images" / "link.png").symlink_to(tmp_path / "secret.png")
    with pytest.raises(InputError) as info:
        list(read_tour(folder))
    assert str(info.value) == f"{folder / 'tour.jsonl'}:1: file: 'images/link.png' leads outside the tour folder"


def test_round_trip_through_tour_writer(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    ranges = rng.uniform(0.1, 9.0, size=181)
    ranges[[3, 50]] = np.inf
    img_dir = tmp_path / "out" / "images"
    img_dir.mkdir(parents=True)
    Image.fromarray(rng.integers(0, 255, size=(6, 8, 3), dtype=np.uint8)).save(img_dir / "f0.png")
    events = [
        OdometryEvent(t=0.0, x=0.0, y=0.0, theta=0.0),
        ScanEvent(t=0.05, angle_min=-math.pi / 2, angle_increment=math.pi / 180, angle_max=math.pi / 2,
                  range_min=0.05, range_max=10.0, ranges=ranges, laser_pose=(0.2, -0.01, 0.05)),
        OdometryEvent(t=0.1, x=0.1 + 1e-13, y=-2.5e-7, theta=3.0),
        ImageEvent(t=0.2, file="images/f0.png"),
        AppearanceEvent(t=0.3, source="camera", probs={"room": 0.7, "hallway": 0.2, "open_area": 0.1}),
        UtteranceEvent(t=0.4, text='this is the "kitchen" — ünïcode'),
        ScanEvent(t=0.5, angle_min=-1.0, angle_increment=0.5, range_min=0.0, range_max=5.0, ranges=[1.0, 2.0, 3.0, 4.0, 5.0]),
    ]  # fmt: skip
    folder = write_tour(tmp_path / "out", events)
    back = list(read_tour(folder, decode_images=True))
    assert len(back) == len(events)
    for a, b in zip(events, back):
        assert type(a) is type(b)
        ra, rb = a.to_record(), b.to_record()
        assert ra == rb
        if isinstance(a, ScanEvent):
            assert isinstance(b, ScanEvent)
            np.testing.assert_array_equal(a.ranges, b.ranges)
            np.testing.assert_array_equal(a.valid_mask(), b.valid_mask())
    # Writing what was read gives the same bytes.
    again = write_tour(tmp_path / "again", back)
    assert (again / "tour.jsonl").read_bytes() == (folder / "tour.jsonl").read_bytes()
    json.loads((folder / "tour.jsonl").read_text().splitlines()[1])  # plain JSON, no NaN


def test_withdraw_names_an_earlier_utterance_once(tmp_path: Path) -> None:
    """The ``withdraw`` extension (docs/io.md): it counts this log's utterances from 0, and each one may be taken
    back once; anything else names the line and the field."""
    said = '{"t": 2, "type": "utterance", "text": "this is the kitchen"}'
    back = '{"t": 3, "type": "withdraw", "utterance": 0}'
    events = list(read_tour(_tour(tmp_path, ODOM, said, back)))
    assert isinstance(events[2], WithdrawEvent) and events[2].utterance == 0
    folder = _tour(tmp_path, ODOM, said, back, back.replace('"t": 3', '"t": 4'), back.replace("0}", "1}"))
    errors: list[InputError] = []
    assert len(list(read_tour(folder, errors=errors))) == 3
    where = folder / "tour.jsonl"
    assert [str(e) for e in errors] == [
        f"{where}:4: utterance: utterance 0 is already withdrawn ({where}:3)",
        f"{where}:5: utterance: no utterance 1 before this event (1 so far, counted from 0)",
    ]
    with pytest.raises(InputError, match=r":2: utterance: no utterance 0 before this event \(0 so far"):
        list(read_tour(_tour(tmp_path, ODOM, back)))
