"""The typed event stream every reader yields (contract: ``shared/spec/tour-log.md``).

Tour folders, CARMEN logs and ROS bags all become the same sequence of these events,
so the mapper, the server and the validator see one door. Scans keep their ranges as a
float64 numpy array; "no return" (``null``, ``Infinity`` or a value outside
``[range_min, range_max]``) is decided by :meth:`ScanEvent.valid_mask`.
"""

from __future__ import annotations

import math
from collections.abc import Container, Iterable
from typing import Annotated, Any, Literal, Union

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from mapping.errors import InputError
from mapping.io.limits import MAX_RANGES_PER_SCAN, MAX_T, MAX_UTTERANCE_CHARS, MIN_T

Finite = Annotated[float, Field(allow_inf_nan=False)]


class _Event(BaseModel):
    model_config = ConfigDict(frozen=True, extra="ignore", arbitrary_types_allowed=True)

    t: Finite
    #: Where the event came from (``file:line``), for error messages; never serialised.
    where: str | None = Field(default=None, exclude=True, repr=False)

    @field_validator("t")
    @classmethod
    def _t_in_range(cls, v: float) -> float:
        # A corrupt stamp past the bound would make every later event "go back in time" (docs/io.md, Limits).
        if not MIN_T <= v <= MAX_T:
            raise ValueError(f"{v!r} is outside {MIN_T:.0f}..{MAX_T:.0f} (seconds; Unix time of 2200-01-01 at most)")
        return v

    def to_record(self) -> dict[str, Any]:
        """The event as one JSON-ready tour-log line."""
        return self.model_dump(mode="json", exclude_none=True)


class OdometryEvent(_Event):
    """Cumulative wheel-odometry pose of the base (CARMEN ``ODOM``); only differences matter."""

    type: Literal["odometry"] = "odometry"
    x: Finite
    y: Finite
    theta: Finite

    @property
    def pose(self) -> NDArray[np.float64]:
        return np.array([self.x, self.y, self.theta])


class ScanEvent(_Event):
    """One planar laser scan, field names of ``sensor_msgs/LaserScan``."""

    type: Literal["scan"] = "scan"
    angle_min: Finite
    angle_increment: Finite
    range_min: Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
    range_max: Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
    ranges: NDArray[np.float64]
    angle_max: Finite | None = None
    laser_pose: tuple[Finite, Finite, Finite] = (0.0, 0.0, 0.0)

    @field_validator("ranges", mode="before")
    @classmethod
    def _ranges_to_array(cls, v: Any) -> NDArray[np.float64]:
        n = v.size if isinstance(v, np.ndarray) else len(v) if isinstance(v, (list, tuple)) else 0
        if n > MAX_RANGES_PER_SCAN:
            raise ValueError(f"{n} ranges, more than {MAX_RANGES_PER_SCAN} per scan")
        if isinstance(v, np.ndarray):
            arr = v.astype(np.float64, copy=False).ravel()
        else:
            if not isinstance(v, (list, tuple)):
                raise ValueError("must be a list of numbers (null or Infinity for no return)")
            out = np.empty(len(v), dtype=np.float64)
            for i, r in enumerate(v):
                if r is None:
                    out[i] = np.inf
                elif isinstance(r, bool) or not isinstance(r, (int, float)):
                    raise ValueError(f"item {i} is {type(r).__name__}, not a number or null")
                else:
                    out[i] = float(r)
            arr = out
        if arr.size == 0:
            raise ValueError("is empty")
        if np.isnan(arr).any():
            i = int(np.flatnonzero(np.isnan(arr))[0])
            raise ValueError(f"item {i} is NaN (use null or Infinity for no return)")
        if np.isneginf(arr).any():  # one value for "no return", so the stored record (null) reads back equal
            arr = np.where(np.isneginf(arr), np.inf, arr)
        return arr

    @model_validator(mode="after")
    def _check_geometry(self) -> ScanEvent:
        if self.angle_increment == 0.0:
            raise ValueError("angle_increment: must not be 0")
        if self.range_max <= self.range_min:
            raise ValueError("range_max: must exceed range_min")
        if self.angle_max is not None:
            n_expected = round((self.angle_max - self.angle_min) / self.angle_increment) + 1
            if n_expected != self.ranges.size:
                raise ValueError(
                    f"ranges: {self.ranges.size} ranges do not match angle_min..angle_max "
                    f"({self.angle_min:g}..{self.angle_max:g} by {self.angle_increment:g} gives {n_expected})"
                )
        return self

    @property
    def n_beams(self) -> int:
        return int(self.ranges.size)

    def angles(self) -> NDArray[np.float64]:
        """Beam angles in the laser frame, ``(n,)``."""
        return self.angle_min + self.angle_increment * np.arange(self.ranges.size)

    def valid_mask(self) -> NDArray[np.bool_]:
        """True where the beam returned: finite and inside ``[range_min, range_max]``."""
        r = self.ranges
        return np.isfinite(r) & (r >= self.range_min) & (r <= self.range_max)

    def points(self, *, in_base: bool = True) -> NDArray[np.float64]:
        """Returned beams as ``(m, 2)`` points, in the base frame (through ``laser_pose``) or the laser frame."""
        m = self.valid_mask()
        a = self.angles()[m]
        r = self.ranges[m]
        pts = np.column_stack([r * np.cos(a), r * np.sin(a)])
        if in_base and any(self.laser_pose):
            lx, ly, lt = self.laser_pose
            c, s = math.cos(lt), math.sin(lt)
            pts = pts @ np.array([[c, s], [-s, c]]) + np.array([lx, ly])
        return pts

    def to_record(self) -> dict[str, Any]:
        rec: dict[str, Any] = {
            "t": self.t,
            "type": "scan",
            "angle_min": self.angle_min,
            "angle_increment": self.angle_increment,
            "range_min": self.range_min,
            "range_max": self.range_max,
            "ranges": [float(r) if math.isfinite(r) else None for r in self.ranges.tolist()],
        }
        if self.angle_max is not None:
            rec["angle_max"] = self.angle_max
        if any(self.laser_pose):
            rec["laser_pose"] = list(self.laser_pose)
        return rec


class ImageEvent(_Event):
    """One camera frame: a path relative to the tour folder, or a server blob name."""

    type: Literal["image"] = "image"
    file: Annotated[str, Field(min_length=1)]


class AppearanceEvent(_Event):
    """An external scene classifier's output for the current place; replaces that source's built-in classifier."""

    type: Literal["appearance"] = "appearance"
    source: Literal["laser", "camera"]
    probs: dict[str, Annotated[float, Field(ge=0.0, allow_inf_nan=False)]]

    @field_validator("probs")
    @classmethod
    def _probs_sum(cls, v: dict[str, float]) -> dict[str, float]:
        total = sum(v.values())
        if not v or total <= 0.0:
            raise ValueError("must hold at least one positive probability")
        return v


class UtteranceEvent(_Event):
    """One typed narration from the guide."""

    type: Literal["utterance"] = "utterance"
    text: Annotated[str, Field(min_length=1, max_length=MAX_UTTERANCE_CHARS)]


class WithdrawEvent(_Event):
    """The guide takes an earlier utterance back (extension of the tour-log contract, docs/io.md): its factors leave
    every particle's semantic graph. ``utterance`` counts this log's ``utterance`` events from 0."""

    type: Literal["withdraw"] = "withdraw"
    utterance: Annotated[int, Field(ge=0, strict=True)]


CorrectionKind = Literal["rename", "not_label", "merge", "split", "not_same"]
NodeSet = Annotated[list[Annotated[int, Field(ge=0, strict=True)]], Field(min_length=1)]


class CorrectionEvent(_Event):
    """A person corrects the map (extension of the tour-log contract, docs/io.md; the model: mapping.corrections).

    The regions it names are stored as node sets (``nodes``, anchors fixed when it was made), so it means the same in
    every particle and on replay: ``rename`` and ``not_label`` ("this is not the kitchen") one set and a ``label``; ``merge``/``not_same``/``split``
    two disjoint sets (``split``: the region's nodes before ``at_node``, and from it on). ``regions`` keeps the region
    ids the person saw (the ML particle's), for the listing only."""

    type: Literal["correction"] = "correction"
    kind: CorrectionKind
    nodes: Annotated[list[NodeSet], Field(min_length=1, max_length=2)]
    label: Annotated[str, Field(min_length=1, max_length=MAX_UTTERANCE_CHARS)] | None = None
    at_node: Annotated[int, Field(ge=0, strict=True)] | None = None
    regions: list[int] = Field(default_factory=list)

    @model_validator(mode="after")
    def _check_kind(self) -> CorrectionEvent:
        labelled = self.kind in ("rename", "not_label")
        if len(self.nodes) != (1 if labelled else 2):
            raise ValueError(f"nodes: a {self.kind} holds {1 if labelled else 2} node set(s), got {len(self.nodes)}")
        if labelled != (self.label is not None):
            raise ValueError(f"label: {'required' if labelled else 'not allowed'} for a {self.kind}")
        if (self.kind == "split") != (self.at_node is not None):
            raise ValueError(f"at_node: {'required' if self.kind == 'split' else 'not allowed'} for a {self.kind}")
        if not labelled and set(self.nodes[0]) & set(self.nodes[1]):
            raise ValueError("nodes: the two node sets must be disjoint")
        return self


class CorrectionWithdrawEvent(_Event):
    """Undo of an earlier correction (extension, docs/io.md): the map becomes the one of the log without it.
    ``correction`` counts this log's ``correction`` events from 0."""

    type: Literal["withdraw_correction"] = "withdraw_correction"
    correction: Annotated[int, Field(ge=0, strict=True)]


Event = Annotated[
    Union[OdometryEvent, ScanEvent, ImageEvent, AppearanceEvent, UtteranceEvent, WithdrawEvent, CorrectionEvent,
          CorrectionWithdrawEvent],
    Field(discriminator="type"),
]
EVENT_TYPES: dict[str, type[_Event]] = {
    "odometry": OdometryEvent,
    "scan": ScanEvent,
    "image": ImageEvent,
    "appearance": AppearanceEvent,
    "utterance": UtteranceEvent,
    "withdraw": WithdrawEvent,
    "correction": CorrectionEvent,
    "withdraw_correction": CorrectionWithdrawEvent,
}
AnyEvent = (OdometryEvent | ScanEvent | ImageEvent | AppearanceEvent | UtteranceEvent | WithdrawEvent | CorrectionEvent
            | CorrectionWithdrawEvent)


WithdrawState = Literal["unknown", "withdrawn", "live"]


def withdraw_state(k: int, *, heard: int, withdrawn: Container[int]) -> WithdrawState:
    """The withdrawal rule, the one place it is written: a ``withdraw`` may take back utterance ``k`` of a stream
    that has ``heard`` utterances so far (counted from 0) only while it is ``"live"`` (heard and not withdrawn yet).
    Readers, the event routes, ``DELETE .../utterances/{index}`` and the mapper each phrase its refusal. A
    ``withdraw_correction`` follows the same rule over the stream's ``correction`` events (:class:`CorrectionLog`)."""
    return "unknown" if not 0 <= k < heard else "withdrawn" if k in withdrawn else "live"


class _StreamRule:
    """A rule checked over a stream read one event at a time: :meth:`check` counts a valid event and names a bad
    one; :meth:`copy` a state to try events on."""

    def check(self, event: AnyEvent) -> str | None:
        raise NotImplementedError

    def copy(self) -> _StreamRule:
        raise NotImplementedError

    def status(self, k: int) -> WithdrawState:
        raise NotImplementedError

    def heard(self) -> int:
        """How many events an undo may name (utterances, corrections) so far."""
        raise NotImplementedError

    def first_error(self, events: Iterable[AnyEvent | None]) -> tuple[int, str] | None:
        """(position, message) of the first of ``events`` (None: a record that is no event) that breaks the rule
        after the events seen so far, or None; this state is not changed (storing the events updates it)."""
        trial = self.copy()
        for i, event in enumerate(events):
            bad = trial.check(event) if event is not None else None
            if bad is not None:
                return i, bad
        return None


class Withdrawals(_StreamRule):
    """The stream rule of ``withdraw`` events (:func:`withdraw_state`) over a stream read one event at a time."""

    def __init__(self) -> None:
        self.utterances = 0
        self.withdrawn: dict[int, str] = {}  # utterance index → where it was withdrawn

    def status(self, k: int) -> WithdrawState:
        return withdraw_state(k, heard=self.utterances, withdrawn=self.withdrawn)

    def heard(self) -> int:
        return self.utterances

    def check(self, event: AnyEvent) -> str | None:
        """Why ``event`` breaks the rule (a message for its ``utterance`` field), else None; counts it when valid."""
        if isinstance(event, UtteranceEvent):
            self.utterances += 1
        elif isinstance(event, WithdrawEvent):
            k = event.utterance
            state = self.status(k)
            if state == "unknown":
                return f"no utterance {k} before this event ({self.utterances} so far, counted from 0)"
            if state == "withdrawn":
                return f"utterance {k} is already withdrawn ({self.withdrawn[k]})"
            self.withdrawn[k] = event.where or "earlier"
        return None

    def copy(self) -> Withdrawals:
        out = Withdrawals()
        out.utterances, out.withdrawn = self.utterances, dict(self.withdrawn)
        return out


class CorrectionLog(_StreamRule):
    """The same rule (:func:`withdraw_state`) for ``withdraw_correction`` events: each names an earlier
    ``correction`` of the stream (counted from 0), at most once."""

    def __init__(self) -> None:
        self.made: list[CorrectionEvent] = []
        self.withdrawn: set[int] = set()

    def status(self, k: int) -> WithdrawState:
        return withdraw_state(k, heard=len(self.made), withdrawn=self.withdrawn)

    def heard(self) -> int:
        return len(self.made)

    def check(self, event: AnyEvent) -> str | None:
        """Why ``event`` breaks the rule (a message for its ``correction`` field), else None; counts it when valid."""
        if isinstance(event, CorrectionEvent):
            self.made.append(event)
        elif isinstance(event, CorrectionWithdrawEvent):
            k = event.correction
            state = self.status(k)
            if state == "unknown":
                return f"no correction {k} before this event ({len(self.made)} so far, counted from 0)"
            if state == "withdrawn":
                return f"correction {k} is already withdrawn"
            self.withdrawn.add(k)
        return None

    def copy(self) -> CorrectionLog:
        out = CorrectionLog()
        out.made, out.withdrawn = list(self.made), set(self.withdrawn)
        return out


def event_from_record(record: Any, *, file: str = "<events>", line: int = 0) -> AnyEvent | None:
    """Validate one decoded JSON record into an event.

    Returns ``None`` for an unknown ``type`` (the contract skips those with a warning);
    raises :class:`InputError` naming ``file:line: field`` for anything malformed.
    """
    if not isinstance(record, dict):
        raise InputError(file, line, "", f"expected a JSON object, got {type(record).__name__}")
    kind = record.get("type")
    if kind is None:
        raise InputError(file, line, "type", "missing")
    if not isinstance(kind, str):
        raise InputError(file, line, "type", f"must be a string, got {type(kind).__name__}")
    model = EVENT_TYPES.get(kind)
    if model is None:
        return None
    try:
        return model.model_validate({**record, "where": f"{file}:{line}"})
    except ValidationError as exc:
        raise input_error_from_validation(exc, file=file, line=line) from None


def input_error_from_validation(exc: ValidationError, *, file: str, line: int) -> InputError:
    """The first pydantic error as ``file:line: field: reason`` (the field path dotted, list items ``[i]``)."""
    err = exc.errors(include_url=False)[0]
    loc = err.get("loc", ())
    parts: list[str] = []
    for p in loc:
        if isinstance(p, int):
            parts.append(f"[{p}]")
        else:
            parts.append(("." if parts else "") + str(p))
    field = "".join(parts)
    msg = str(err.get("msg", "invalid"))
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if err.get("type") == "missing":
        msg = "missing"
    # Model-level checks name their field at the start of the message ("ranges: ...").
    if not field and ": " in msg:
        field, msg = msg.split(": ", 1)
    return InputError(file, line, field, msg)
