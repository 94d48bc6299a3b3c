"""The route reader rejects malformed input naming file, line and field (spec/urban-route.md)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from mapping.errors import InputError, InputErrors
from mapping.urban.route import enu_to_gnss, gnss_to_enu, read_route

CAM = {"fx": 100.0, "fy": 100.0, "cx": 40.0, "cy": 30.0, "baseline": 0.12}


def make_route(root: Path, lines: list[dict | str], *, images: int = 3) -> Path:
    (root / "labels").mkdir(parents=True, exist_ok=True)
    for i in range(images):
        cv2.imwrite(str(root / "labels" / f"{i:06d}.png"), np.zeros((60, 80), np.uint8))
    text = "".join((x if isinstance(x, str) else json.dumps(x)) + "\n" for x in lines)
    (root / "frames.jsonl").write_text(text)
    return root


def good(i: int, **extra: object) -> dict:
    rec = {"frame": f"{i:06d}", "t": float(i), "pose": [i, 0, 0, 0], "labels": f"labels/{i:06d}.png"}
    rec.update(extra)
    return rec


def test_good_route_reads(tmp_path: Path) -> None:
    r = read_route(make_route(tmp_path, [good(0, camera=CAM), good(1), good(2)]))
    assert r.names == ["000000", "000001", "000002"]
    assert r.frames[2].camera is not None and r.frames[2].camera.fx == 100.0  # first line's camera holds
    assert r.classes.index("road") == 4 and r.truth is None


@pytest.mark.parametrize(
    "bad, message",
    [
        ({"frame": "000001", "pose": [1, 0, 0, 0], "labels": "labels/000001.png"}, "frames.jsonl:2: t: Field required"),
        (good(1, pose=[1, 0, 0]), "frames.jsonl:2: pose: expected [x, y, z, yaw] as numbers (Field required)"),
        (good(1, labels="labels/nope.png"), "frames.jsonl:2: labels: file not found: labels/nope.png"),
        (good(1, disparity="labels/000001.png", camera={"fx": 1, "fy": 1, "cx": 0, "cy": 0}),
         "frames.jsonl:2: camera: disparity or stereo needs a camera with a baseline"),
        (good(1, camera={"fx": -1, "fy": 1, "cx": 0, "cy": 0}),
         "frames.jsonl:2: camera.fx: Input should be greater than 0"),
        ('{"frame": "000001", "t": ', "frames.jsonl:2: json: Expecting value"),
        (good(0), "frames.jsonl:2: frame: frame '000000' repeats"),
    ],
)
def test_malformed_line_names_file_line_field(tmp_path: Path, bad: dict | str, message: str) -> None:
    root = make_route(tmp_path, [good(0), bad, good(2)])
    with pytest.raises(InputError) as err:
        read_route(root)
    assert str(err.value) == f"{root / message.split(':')[0]}:{message.split(':', 1)[1]}"
    assert err.value.line == 2


def test_all_bad_records_reported_together(tmp_path: Path) -> None:
    root = make_route(tmp_path, [good(0), good(1, t="soon"), good(2, pose="here")])
    with pytest.raises(InputErrors) as err:
        read_route(root)
    assert [(e.line, e.field) for e in err.value.errors] == [(2, "t"), (3, "pose")]


def test_time_going_back_and_bad_truth_and_classes(tmp_path: Path) -> None:
    root = make_route(tmp_path, [good(0), good(1, t=-1.0)])
    with pytest.raises(InputError, match=r"frames.jsonl:2: t: time goes back"):
        read_route(root)
    root = make_route(tmp_path / "b", [good(0), good(1)])
    (root / "truth.jsonl").write_text('{"frame": "000000", "area": 1}\n{"frame": "000009", "area": 1}\n')
    with pytest.raises(InputError, match=r"truth.jsonl:2: frame: unknown frame '000009'"):
        read_route(root)
    (root / "truth.jsonl").write_text('{"frame": "000000", "area": "x"}\n')
    with pytest.raises(InputError, match=r"truth.jsonl:1: area: expected an integer area"):
        read_route(root)
    (root / "truth.jsonl").unlink()
    (root / "classes.json").write_text('{"classes": ["Sky", "Sky"], "unlabelled": 11}')
    with pytest.raises(InputError, match=r"classes.json:1: classes: class names repeat"):
        read_route(root)
    (root / "classes.json").write_text('{"classes": ["Sky", "Building", "Road", "Pavement"], "unlabelled": 11}')
    r = read_route(root)
    assert r.classes.index("road") == 2 and r.classes.index("sidewalk") == 3 and r.classes.entity_classes == (0, 1, 2, 3)


def test_gnss_route_converts_to_local_enu(tmp_path: Path) -> None:
    origin = (41.1349, 24.888, 50.0)
    pts = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [100.0, 50.0, 0.0]])
    lla = enu_to_gnss(pts, origin)
    np.testing.assert_allclose(gnss_to_enu(lla, origin), pts, atol=1e-4)
    lines = [{"frame": f"{i:06d}", "t": float(i), "gnss": list(map(float, lla[i])), "labels": f"labels/{i:06d}.png"}
             for i in range(3)]  # fmt: skip
    r = read_route(make_route(tmp_path, lines))
    np.testing.assert_allclose([f.pose[:2] for f in r.frames], pts[:, :2], atol=1e-3)
    assert r.frames[0].pose[3] == pytest.approx(0.0, abs=1e-6)  # heading east, toward the next fix
    assert r.frames[1].pose[3] == pytest.approx(np.pi / 2, abs=1e-6)
