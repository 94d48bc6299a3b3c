"""TUM trajectory files: round trip, precision, errors naming file:line: field, truth export."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mapping.errors import InputError
from mapping.io.truth import Truth, read_truth
from mapping.io.tum import Trajectory, export_truth, format_tum_line, read_tum, truth_trajectory, write_tum


def test_line_format_has_eight_fields_and_yaw_quaternion() -> None:
    line = format_tum_line(1134864629.895182, np.array([1.5, -2.0, np.pi / 2]))
    fields = line.split()
    assert len(fields) == 8
    assert all(len(f.split(".")[1]) >= 6 for f in fields)
    assert fields[0] == "1134864629.895181894"  # the nearest double, 9 decimals
    qx, qy, qz, qw = map(float, fields[4:])
    assert (qx, qy) == (0.0, 0.0)
    assert qz == pytest.approx(np.sqrt(0.5), abs=1e-9) and qw == pytest.approx(np.sqrt(0.5), abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(-1e3, 1e3, allow_nan=False),
            st.floats(-1e3, 1e3, allow_nan=False),
            st.floats(-np.pi + 1e-6, np.pi - 1e-6),
        ),
        min_size=1,
        max_size=20,
    )
)
def test_round_trip_within_written_precision(tmp_path_factory: pytest.TempPathFactory, rows: list) -> None:
    poses = np.array(rows)
    t = 1000.0 + np.arange(len(poses)) * 0.2
    p = tmp_path_factory.mktemp("tum") / "traj.tum"
    write_tum(p, Trajectory(t, poses))
    back = read_tum(p)
    np.testing.assert_allclose(back.t, t, atol=1e-9)
    np.testing.assert_allclose(back.poses[:, :2], poses[:, :2], atol=1e-9)
    dth = np.angle(np.exp(1j * (back.poses[:, 2] - poses[:, 2])))
    assert np.max(np.abs(dth)) < 1e-8


def test_written_bytes_are_deterministic(tmp_path: Path) -> None:
    traj = Trajectory(np.array([0.0, 1.0]), np.array([[0.0, -0.0, 0.0], [1.0, 2.0, -3.0]]))
    a, b = tmp_path / "a.tum", tmp_path / "b.tum"
    write_tum(a, traj)
    write_tum(b, read_tum(a))
    assert a.read_bytes() == b.read_bytes()
    assert "-0.000000000" not in a.read_text()


def test_too_few_decimals_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="at least 6 decimals"):
        write_tum(tmp_path / "x.tum", Trajectory(np.zeros(1), np.zeros((1, 3))), decimals=4)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0 0 0 0 0 0 0 1\n1 1 0 0 0 0\n", ":2: qz: expected 8 numbers 't x y z qx qy qz qw', got 6"),
        ("# header\n0 0 abc 0 0 0 0 1\n", ":2: y: not a number: 'abc'"),
        ("0 0 0 0 0 0 0 1\n1 nan 0 0 0 0 0 1\n", ":2: x: not finite: 'nan'"),
        ("5 0 0 0 0 0 0 1\n4 0 0 0 0 0 0 1\n", ":2: t: time goes backwards (4.0 after 5.0)"),
        ("5 0 0 0 0 0 0 0\n", ":1: qw: zero quaternion"),
        ("# only a comment\n", ": no poses"),
    ],
)
def test_read_errors_name_line_and_field(tmp_path: Path, text: str, message: str) -> None:
    p = tmp_path / "bad.tum"
    p.write_text(text)
    with pytest.raises(InputError) as info:
        read_tum(p)
    assert str(info.value) == f"{p}{message}"


def test_export_truth_matches_truth_records(tour_dir: Path, truth: Truth) -> None:
    out = export_truth(tour_dir, tour_dir / "truth.tum")
    back = read_tum(out)
    assert len(back) == len(truth)
    np.testing.assert_allclose(back.t, truth.t, atol=1e-9)
    want = truth_trajectory(read_truth(tour_dir)).poses
    np.testing.assert_allclose(back.poses[:, :2], want[:, :2], atol=1e-9)
    # ±pi are the same heading: compare on the circle.
    assert np.max(np.abs(np.angle(np.exp(1j * (back.poses[:, 2] - want[:, 2]))))) < 1e-8
    np.testing.assert_allclose(want[:, :2], [[r.x, r.y] for r in truth.records])
