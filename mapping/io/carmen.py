"""CARMEN logs (``.clf``, ``.log``, gzip-compressed too) as the typed event stream.

Messages read (field order from CARMEN's ``readlog.c`` string parsers):

* ``FLASER n r_1..r_n x y theta odom_x odom_y odom_theta ipc_timestamp ipc_hostname logger_timestamp``;
  ``x y theta`` is the laser's pose, ``odom_*`` the robot's. Beam angles follow CARMEN's
  convention for the beam count (``carmen_laser_guess_fov`` / ``..._angle_increment``):
  start −π/2; 1° steps for 180/181 beams, 0.5° for 360/361, 0.25° for 400/401, else
  π/(n−1). So 181 and 361 beams span ±90°, while 180 and 360 stop one step short of +90°
  ("last beam ignored" in CARMEN). Range max is CARMEN's guess for FLASER, 80 m.
* ``ROBOTLASER1 laser_type start_angle fov angular_resolution maximum_range accuracy
  remission_mode n r_1..r_n m e_1..e_m laser_x laser_y laser_theta robot_x robot_y robot_theta
  tv rv forward_safety_dist side_safety_dist turn_axis ipc_timestamp ipc_hostname logger_timestamp``:
  its own angles and range max; ``laser_pose`` = robot pose⁻¹ ⊕ laser pose.
* ``ODOM x y theta tv rv accel ipc_timestamp ipc_hostname logger_timestamp``.
* ``PARAM robot_frontlaser_offset`` (and ``..._side_offset``, ``..._angular_offset``):
  the FLASER ``laser_pose`` from then on.

Everything else (``RLASER``, ``NEFF``, ``SYNC``, ``TRUEPOS``, comments …) is skipped.
``pose_source`` picks the odometry stream: ``"odom"`` = ``ODOM`` lines, or the laser messages'
robot pose when the log has none; ``"flaser"`` = the laser messages' pose (FLASER ``x y theta``
taken back to the base through the laser offset; ROBOTLASER1 robot pose), for the Radish
"corrected" logs whose FLASER poses are SLAM-corrected.

Events carry ``ipc_timestamp`` and are sorted by it (stable; odometry before a scan of the
same time): CARMEN writes lines in logger order, and real logs have IPC stamps that step
back by up to seconds.
"""

from __future__ import annotations

import gzip
import math
import re
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Literal

import numpy as np
from pydantic import ValidationError

from mapping.errors import InputError, raise_or_collect
from mapping.events import AnyEvent, OdometryEvent, ScanEvent, input_error_from_validation
from mapping.geometry import between, compose, inverse
from mapping.io.limits import bounded_lines

PoseSource = Literal["odom", "flaser"]

#: CARMEN's guessed FLASER maximum range (``config.maximum_range = 80.0`` in readlog.c).
FLASER_RANGE_MAX = 80.0

_FLASER_TAIL = ("x", "y", "theta", "odom_x", "odom_y", "odom_theta", "ipc_timestamp")
_ODOM_FIELDS = ("x", "y", "theta", "tv", "rv", "accel", "ipc_timestamp")
_RL_HEAD = ("laser_type", "start_angle", "fov", "angular_resolution", "maximum_range", "accuracy", "remission_mode")
_RL_TAIL = (
    "laser_x", "laser_y", "laser_theta", "robot_x", "robot_y", "robot_theta",
    "tv", "rv", "forward_safety_dist", "side_safety_dist", "turn_axis", "ipc_timestamp",
)  # fmt: skip
_OFFSET_PARAMS = {
    "robot_frontlaser_offset": 0,
    "robot_frontlaser_side_offset": 1,
    "robot_frontlaser_angular_offset": 2,
}
#: CARMEN's front-laser maximum range parameter; overrides ``range_max`` for later FLASER lines.
_RANGE_MAX_PARAM = "robot_front_laser_max"


def flaser_angles(n: int) -> tuple[float, float]:
    """``(angle_min, angle_increment)`` of a FLASER scan of ``n`` beams by CARMEN's convention."""
    if n in (180, 181):
        inc = math.pi / 180.0
    elif n in (360, 361):
        inc = math.pi / 360.0
    elif n in (400, 401):
        inc = math.pi / 720.0
    else:
        inc = math.pi / (n - 1) if n > 1 else math.pi
    return -math.pi / 2.0, inc


def _open_text(path: Path) -> IO[str]:
    with path.open("rb") as fh:
        magic = fh.read(2)
    if magic == b"\x1f\x8b":
        return gzip.open(path, "rt", encoding="ascii", errors="replace", newline="\n")
    # Lines end at "\n" only, as an editor numbers them: a stray "\r" must not shift the line numbers.
    return path.open("r", encoding="ascii", errors="replace", newline="\n")


class _Line:
    """One tokenised log line, with number parsing that names the field on failure."""

    def __init__(self, tokens: list[str], where: str, line: int) -> None:
        self.tok = tokens
        self.where = where
        self.line = line

    def num(self, i: int, field: str) -> float:
        try:
            v = float(self.tok[i])
        except IndexError:
            raise InputError(self.where, self.line, field, "missing") from None
        except ValueError:
            raise InputError(self.where, self.line, field, f"not a number: {self.tok[i]!r}") from None
        if not math.isfinite(v):
            raise InputError(self.where, self.line, field, f"not a finite number: {self.tok[i]!r}")
        return v

    def count(self, i: int, field: str) -> int:
        v = self.num(i, field)
        if v != int(v) or v < 1:
            raise InputError(self.where, self.line, field, f"not a positive whole number: {self.tok[i]!r}")
        return int(v)

    def ranges(self, start: int, n: int) -> np.ndarray:
        try:
            return np.array(self.tok[start : start + n], dtype=np.float64)
        except ValueError:
            for k in range(n):
                self.num(start + k, f"range[{k}]")
            raise  # unreachable: one token above failed to parse

    def need(self, n_fields: int, what: str) -> None:
        if len(self.tok) != n_fields:
            raise InputError(
                self.where, self.line, "num_readings" if "readings" in what else "",
                f"{what} needs {n_fields} fields, the line has {len(self.tok)}",
            )  # fmt: skip


def read_carmen(
    path: str | Path,
    *,
    pose_source: PoseSource = "odom",
    errors: list[InputError] | None = None,
    range_max: float = FLASER_RANGE_MAX,
) -> Iterator[AnyEvent]:
    """Yield the events of a CARMEN log sorted by ``ipc_timestamp``.

    ``errors=None`` fails fast: the events of the lines read before the bad one are yielded
    (sorted), then the :class:`InputError` is raised. A list collects every bad line instead.
    ``range_max`` applies to FLASER (CARMEN guesses 80 m; ACES logs use 50 m for no return)
    until a ``PARAM robot_front_laser_max`` line sets it.
    """
    if pose_source not in ("odom", "flaser"):
        raise ValueError(f"pose_source must be 'odom' or 'flaser', not {pose_source!r}")
    p = Path(path)
    where = str(p)
    if not p.is_file():
        raise InputError(where, 0, "", "does not exist")
    scans: list[tuple[float, int, AnyEvent]] = []
    odom_lines: list[tuple[float, int, AnyEvent]] = []
    laser_odom: list[tuple[float, int, AnyEvent]] = []  # robot poses of laser messages
    offset = [0.0, 0.0, 0.0]
    lineno = 0
    pending: InputError | None = None
    shape = _Shape()
    n_errors = len(errors) if errors is not None else 0
    try:
        with _open_text(p) as fh:
            for lineno, text in bounded_lines(fh, where=where, errors=errors):
                tokens = text.split()
                if not tokens or tokens[0].startswith("#"):
                    continue
                kind = tokens[0]
                shape.see(lineno, text, kind)
                try:
                    ln = _Line(tokens, where, lineno)
                    if kind == "FLASER":
                        scan, base = _flaser(ln, offset=tuple(offset), pose_source=pose_source, range_max=range_max)
                    elif kind == "ROBOTLASER1":
                        scan, base = _robotlaser1(ln)
                    elif kind == "ODOM":
                        ln.need(10, "ODOM")
                        x, y, th = (ln.num(1 + k, f) for k, f in enumerate(_ODOM_FIELDS[:3]))
                        t = ln.num(7, "ipc_timestamp")
                        odom_lines.append((t, lineno, _odom(t, (x, y, th), where, lineno)))
                        shape.records += 1
                        continue
                    elif kind == "PARAM" and len(tokens) >= 3 and tokens[1] in _OFFSET_PARAMS:
                        offset[_OFFSET_PARAMS[tokens[1]]] = ln.num(2, tokens[1])
                        continue
                    elif kind == "PARAM" and len(tokens) >= 3 and tokens[1] == _RANGE_MAX_PARAM:
                        range_max = ln.num(2, tokens[1])
                        continue
                    else:
                        continue
                except InputError as err:
                    raise_or_collect(err, errors)
                    continue
                scans.append((scan.t, lineno, scan))
                laser_odom.append((scan.t, lineno, _odom(scan.t, tuple(base), where, lineno)))
                shape.records += 1
    except InputError as err:
        pending = err
    except (OSError, EOFError, zlib.error, UnicodeDecodeError) as exc:
        pending = InputError(where, lineno + 1, "", f"truncated or corrupt log ({exc})")
    if pending is None and (errors is None or len(errors) == n_errors):
        pending = shape.not_carmen(where)
    if pending is not None and errors is not None:
        errors.append(pending)
        pending = None
    odometry = odom_lines if (pose_source == "odom" and odom_lines) else laser_odom
    # Odometry sorts before a scan of the same stamp, so the scan's pose is that reading exactly.
    merged = [(t, 0, n, e) for t, n, e in odometry] + [(t, 1, n, e) for t, n, e in scans]
    merged.sort(key=lambda r: (r[0], r[1], r[2]))
    for rec in merged:
        yield rec[3]
    if pending is not None:
        raise pending


_MESSAGE = re.compile(r"[A-Z][A-Z0-9_]*")
_BINARY = re.compile(r"[^\t\n\v\f\r\x20-\x7e]")


class _Shape:
    """Whether a file is a CARMEN log at all: a log that yields no record and holds binary data, or holds no line
    that looks like a CARMEN message (an upper-case name first), is refused rather than read as an empty log."""

    def __init__(self) -> None:
        self.records = 0
        self.messages = 0
        self.foreign: tuple[int, str] | None = None  # first line that is no CARMEN message
        self.binary: tuple[int, int] | None = None  # first line with bytes that are not text, and its column

    def see(self, line: int, text: str, kind: str) -> None:
        if self.records:  # a log with records is a log: nothing more to look at
            return
        if self.binary is None and (m := _BINARY.search(text)) is not None:
            self.binary = (line, m.start() + 1)
        if _MESSAGE.fullmatch(kind):
            self.messages += 1
        elif self.foreign is None:
            self.foreign = (line, kind)

    def not_carmen(self, where: str) -> InputError | None:
        if self.records:
            return None
        known = "no line is a FLASER, ROBOTLASER1 or ODOM message"
        if self.binary is not None:
            line, col = self.binary
            return InputError(where, line, "", f"not a CARMEN log: binary data at column {col}, and {known}")
        if self.messages == 0 and self.foreign is not None:
            line, kind = self.foreign
            shown = kind if len(kind) <= 20 else kind[:17] + "..."
            return InputError(where, line, "", f"not a CARMEN log: {known} (this line starts with {shown!r})")
        return None


def _odom(t: float, pose: tuple[float, ...], where: str, line: int) -> OdometryEvent:
    try:
        return OdometryEvent(t=t, x=pose[0], y=pose[1], theta=pose[2], where=f"{where}:{line}")
    except ValidationError as exc:
        raise _carmen_error(exc, where, line) from None


def _scan(ln: _Line, **fields: object) -> ScanEvent:
    try:
        return ScanEvent.model_validate({**fields, "where": f"{ln.where}:{ln.line}"})
    except ValidationError as exc:
        raise _carmen_error(exc, ln.where, ln.line) from None


def _carmen_error(exc: ValidationError, where: str, line: int) -> InputError:
    """A model's error under CARMEN's field names (the event's ``t`` is the line's ``ipc_timestamp``)."""
    err = input_error_from_validation(exc, file=where, line=line)
    return InputError(where, line, "ipc_timestamp", err.reason) if err.field == "t" else err


def _flaser(
    ln: _Line, *, offset: tuple[float, ...], pose_source: PoseSource, range_max: float
) -> tuple[ScanEvent, np.ndarray]:
    n = ln.count(1, "num_readings")
    ln.need(n + 11, f"FLASER with {n} readings")
    ranges = ln.ranges(2, n)
    laser = np.array([ln.num(2 + n + k, f) for k, f in enumerate(_FLASER_TAIL[:3])])
    robot = [ln.num(5 + n + k, f) for k, f in enumerate(("odom_x", "odom_y", "odom_theta"))]
    t = ln.num(8 + n, "ipc_timestamp")
    amin, inc = flaser_angles(n)
    scan = _scan(
        ln, t=t, angle_min=amin, angle_increment=inc, angle_max=amin + (n - 1) * inc,
        range_min=0.0, range_max=range_max, ranges=ranges, laser_pose=offset,
    )  # fmt: skip
    if pose_source == "flaser":
        # x y theta is the laser's pose; the odometry stream is the base's.
        base = compose(laser, inverse(np.array(offset)))
    else:
        base = np.array(robot)
    return scan, base


def _robotlaser1(ln: _Line) -> tuple[ScanEvent, np.ndarray]:
    head = [ln.num(1 + k, f) for k, f in enumerate(_RL_HEAD)]
    _, start, _fov, res, max_range, _, _ = head
    n = ln.count(8, "num_readings")
    if len(ln.tok) < 10 + n:
        ln.need(24 + n, f"ROBOTLASER1 with {n} readings")
    ranges = ln.ranges(9, n)
    m_v = ln.num(9 + n, "num_remissions")
    if m_v != int(m_v) or m_v < 0:
        raise InputError(
            ln.where, ln.line, "num_remissions",
            f"not a whole number: {ln.tok[9 + n]!r} (after {n} readings: is num_readings right?)",
        )  # fmt: skip
    m = int(m_v)
    ln.need(24 + n + m, f"ROBOTLASER1 with {n} readings and {m} remissions")
    base_i = 10 + n + m
    tail = [ln.num(base_i + k, f) for k, f in enumerate(_RL_TAIL)]
    laser_world, robot = np.array(tail[0:3]), np.array(tail[3:6])
    t = tail[11]
    # The laser offset in the base frame (the message carries both poses in the world frame).
    lp = between(robot, laser_world)
    scan = _scan(
        ln, t=t, angle_min=start, angle_increment=res, range_min=0.0, range_max=max_range,
        ranges=ranges, laser_pose=(float(lp[0]), float(lp[1]), float(lp[2])),
    )  # fmt: skip
    return scan, robot
