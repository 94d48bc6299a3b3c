"""CARMEN reader on logs the tests write: angle convention, pose sources, ROBOTLASER1, errors."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pytest

from mapping.errors import InputError
from mapping.events import OdometryEvent, ScanEvent
from mapping.geometry import compose
from mapping.io.carmen import flaser_angles, read_carmen


def flaser(n: int, *, t: float, laser: tuple[float, float, float] = (0, 0, 0),
           robot: tuple[float, float, float] = (0, 0, 0), r: float = 1.5) -> str:  # fmt: skip
    ranges = " ".join(f"{r + 0.01 * i:.2f}" for i in range(n))
    pose = " ".join(f"{v:.6f}" for v in (*laser, *robot))
    return f"FLASER {n} {ranges} {pose} {t:.6f} host {t + 0.001:.6f}"


def odom(x: float, y: float, th: float, *, t: float) -> str:
    return f"ODOM {x} {y} {th} 0 0 0 {t:.6f} host {t:.6f}"


def robotlaser1(n: int, *, t: float, laser: tuple[float, float, float], robot: tuple[float, float, float],
                start: float = -1.0, res: float = 0.01, max_range: float = 30.0, remissions: int = 2) -> str:  # fmt: skip
    ranges = " ".join("2.0" for _ in range(n))
    rem = " ".join("0.5" for _ in range(remissions))
    pose = " ".join(f"{v:.6f}" for v in (*laser, *robot))
    return (f"ROBOTLASER1 0 {start} {n * res} {res} {max_range} 0.01 0 {n} {ranges} {remissions} {rem} "
            f"{pose} 0.3 0.1 0.5 0.2 1.0 {t:.6f} host {t:.6f}")  # fmt: skip


def _log(tmp_path: Path, *lines: str, name: str = "run.clf", gz: bool = False) -> Path:
    text = "# CARMEN log\n" + "".join(line + "\n" for line in lines)
    p = tmp_path / name
    if gz:
        p.write_bytes(gzip.compress(text.encode()))
    else:
        p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("n", "inc_deg", "last_deg"),
    [(181, 1.0, 90.0), (180, 1.0, 89.0), (361, 0.5, 90.0), (360, 0.5, 89.5), (401, 0.25, 10.0), (91, 2.0, 90.0)],
)
def test_flaser_angle_convention(n: int, inc_deg: float, last_deg: float) -> None:
    amin, inc = flaser_angles(n)
    assert amin == pytest.approx(-math.pi / 2)
    assert math.degrees(inc) == pytest.approx(inc_deg)
    assert math.degrees(amin + (n - 1) * inc) == pytest.approx(last_deg)


def test_flaser_scan_fields_and_odom_triple_without_odom_lines(tmp_path: Path) -> None:
    p = _log(tmp_path, flaser(361, t=10.0, laser=(1, 2, 0.1), robot=(1, 2, 0.1)),
             flaser(361, t=10.2, laser=(1.1, 2, 0.1), robot=(1.1, 2, 0.1)))  # fmt: skip
    events = list(read_carmen(p))
    assert [e.type for e in events] == ["odometry", "scan", "odometry", "scan"]
    scan = events[1]
    assert isinstance(scan, ScanEvent)
    assert scan.n_beams == 361 and scan.t == 10.0
    assert scan.angles()[0] == pytest.approx(-math.pi / 2) and scan.angles()[-1] == pytest.approx(math.pi / 2)
    assert scan.range_max == 80.0 and scan.ranges[0] == pytest.approx(1.5)
    assert events[2].pose.tolist() == pytest.approx([1.1, 2.0, 0.1])


def test_odom_lines_win_over_flaser_poses_and_events_are_sorted(tmp_path: Path) -> None:
    p = _log(tmp_path, odom(0, 0, 0, t=1.0), flaser(181, t=1.5, laser=(9, 9, 0), robot=(9, 9, 0)),
             odom(0.5, 0, 0, t=2.0), odom(0.25, 0, 0, t=1.4))  # ipc stamps step back: sorted on read  # fmt: skip
    events = list(read_carmen(p, pose_source="odom"))
    assert [(e.type, e.t) for e in events] == [("odometry", 1.0), ("odometry", 1.4), ("scan", 1.5), ("odometry", 2.0)]
    assert all(isinstance(e, OdometryEvent) and e.x < 1 for e in events if e.type == "odometry")


def test_pose_source_flaser_uses_laser_pose_back_to_base(tmp_path: Path) -> None:
    base = np.array([3.0, -1.0, 0.7])
    laser = compose(base, np.array([0.2, 0.0, 0.0]))
    p = _log(tmp_path, "PARAM robot_frontlaser_offset 0.2 host 0", odom(0, 0, 0, t=1.0),
             flaser(181, t=1.5, laser=tuple(laser), robot=(50, 50, 0)))  # fmt: skip
    events = list(read_carmen(p, pose_source="flaser"))
    assert [e.type for e in events] == ["odometry", "scan"]
    assert events[0].pose == pytest.approx(base, abs=1e-5)
    assert events[1].laser_pose == (0.2, 0.0, 0.0)


def test_param_range_max_and_side_offsets(tmp_path: Path) -> None:
    p = _log(tmp_path, "PARAM robot_front_laser_max 50.0 host 0", "PARAM robot_frontlaser_side_offset 0.1 host 0",
             "PARAM robot_frontlaser_angular_offset 0.05 host 0", flaser(181, t=1.0, r=50.0))  # fmt: skip
    scan = [e for e in read_carmen(p) if isinstance(e, ScanEvent)][0]
    assert scan.range_max == 50.0 and scan.laser_pose == (0.0, 0.1, 0.05)
    assert scan.valid_mask()[0]  # 50.0 is a return at the max, 50.01 beyond it is not
    assert not scan.valid_mask()[1]


def test_robotlaser1_carries_its_own_angles_and_offset(tmp_path: Path) -> None:
    robot = np.array([2.0, 1.0, math.pi / 2])
    laser = compose(robot, np.array([0.22, 0.05, 0.0]))
    p = _log(tmp_path, robotlaser1(101, t=5.0, laser=tuple(laser), robot=tuple(robot), start=-0.5, res=0.01))
    events = list(read_carmen(p))
    scan = events[1]
    assert isinstance(scan, ScanEvent) and scan.n_beams == 101
    assert scan.angle_min == -0.5 and scan.angle_increment == 0.01 and scan.range_max == 30.0
    assert scan.laser_pose == pytest.approx((0.22, 0.05, 0.0), abs=1e-5)
    assert events[0].pose == pytest.approx(robot, abs=1e-6)


def test_gzip_log_reads_like_plain(tmp_path: Path) -> None:
    lines = [odom(0, 0, 0, t=1.0), flaser(180, t=1.1), "NEFF 12.5", "RLASER 3 1 1 1 0 0 0 0 0 0 1.2 h 1.2"]
    plain = list(read_carmen(_log(tmp_path, *lines)))
    packed = list(read_carmen(_log(tmp_path, *lines, name="run.log.gz", gz=True)))
    assert [e.to_record() for e in plain] == [e.to_record() for e in packed]
    assert [e.type for e in packed] == ["odometry", "scan"]


def _err(tmp_path: Path, line: str) -> str:
    p = _log(tmp_path, odom(0, 0, 0, t=0.5), line)
    with pytest.raises(InputError) as info:
        list(read_carmen(p))
    return str(info.value).removeprefix(f"{p}:")


CARMEN_CORPUS = [
    ("too_few_fields", "FLASER 3 1.0 2.0", "3: num_readings: FLASER with 3 readings needs 14 fields, the line has 4"),
    ("count_off_by_one", flaser(181, t=1.0).replace("FLASER 181", "FLASER 180"),
     "3: num_readings: FLASER with 180 readings needs 191 fields, the line has 192"),
    ("range_not_number", flaser(5, t=1.0).replace("1.52", "abc"), "3: range[2]: not a number: 'abc'"),
    ("pose_not_number", "FLASER 2 1 1 0 zero 0 0 0 0 1.0 h 1.0", "3: y: not a number: 'zero'"),
    ("pose_nan", "FLASER 2 1 1 0 0 nan 0 0 0 1.0 h 1.0", "3: theta: not a finite number: 'nan'"),
    ("count_not_whole", "FLASER 2.5 1 1 0 0 0 0 0 0 1.0 h 1.0", "3: num_readings: not a positive whole number: '2.5'"),
    ("count_missing", "FLASER", "3: num_readings: missing"),
    ("range_nan", "FLASER 2 1 nan 0 0 0 0 0 0 1.0 h 1.0", "3: ranges: item 1 is NaN (use null or Infinity for no return)"),
    ("odom_short", "ODOM 1 2 3 0 0 0 7.0", "3: ODOM needs 10 fields, the line has 8"),
    ("odom_time_not_number", "ODOM 1 2 3 0 0 0 soon h 1", "3: ipc_timestamp: not a number: 'soon'"),
    ("robotlaser1_count_too_low",
     robotlaser1(10, t=1.0, laser=(0, 0, 0), robot=(0, 0, 0)).replace(" 0 10 ", " 0 9 ", 1),
     "3: num_readings: ROBOTLASER1 with 9 readings and 2 remissions needs 35 fields, the line has 36"),
    ("robotlaser1_count_too_high",
     robotlaser1(10, t=1.0, laser=(0, 0, 0), robot=(0, 0, 0)).replace(" 0 10 ", " 0 11 ", 1),
     "3: num_remissions: not a whole number: '0.5' (after 11 readings: is num_readings right?)"),
    ("robotlaser1_truncated", "ROBOTLASER1 0 -1.5 3.1 0.01 30 0.01 0 100 1 2 3",
     "3: num_readings: ROBOTLASER1 with 100 readings needs 124 fields, the line has 12"),
    ("robotlaser1_bad_resolution", robotlaser1(3, t=1.0, laser=(0, 0, 0), robot=(0, 0, 0), res=0.0),
     "3: angle_increment: must not be 0"),
    ("param_offset_not_number", "PARAM robot_frontlaser_offset front host 0", "3: robot_frontlaser_offset: not a number: 'front'"),
]  # fmt: skip


@pytest.mark.parametrize(("name", "line", "expected"), CARMEN_CORPUS, ids=[c[0] for c in CARMEN_CORPUS])
def test_bad_carmen_lines(tmp_path: Path, name: str, line: str, expected: str) -> None:
    assert _err(tmp_path, line) == expected


def test_fail_fast_yields_good_lines_before_the_bad_one(tmp_path: Path) -> None:
    p = _log(tmp_path, odom(0, 0, 0, t=1.0), flaser(181, t=1.1), "FLASER 3 x", odom(1, 0, 0, t=2.0))
    got = []
    with pytest.raises(InputError) as info:
        for ev in read_carmen(p):
            got.append(ev)
    assert [e.type for e in got] == ["odometry", "scan"]
    assert info.value.line == 4


def test_collect_all_goes_on(tmp_path: Path) -> None:
    p = _log(tmp_path, odom(0, 0, 0, t=1.0), "FLASER 3 x", flaser(181, t=1.1), "ODOM a", odom(1, 0, 0, t=2.0))
    errors: list[InputError] = []
    events = list(read_carmen(p, errors=errors))
    assert [e.type for e in events] == ["odometry", "scan", "odometry"]
    assert [(e.line, e.field) for e in errors] == [(3, "num_readings"), (5, "")]


def test_truncated_gzip_is_an_input_error(tmp_path: Path) -> None:
    lines = [odom(i * 0.1, 0, 0, t=float(i)) for i in range(2000)]
    p = _log(tmp_path, *lines, name="cut.log.gz", gz=True)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    errors: list[InputError] = []
    events = list(read_carmen(p, errors=errors))
    assert 0 < len(events) < 2000
    assert len(errors) == 1 and errors[0].file == str(p)
    assert "truncated or corrupt log (Compressed file ended before the end-of-stream marker was reached)" in str(errors[0])


def test_bad_pose_source_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="pose_source must be 'odom' or 'flaser', not 'gps'"):
        list(read_carmen(_log(tmp_path, odom(0, 0, 0, t=1.0)), pose_source="gps"))  # type: ignore[arg-type]
