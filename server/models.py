"""Pydantic models of the API's bodies and answers (the boundary; the library has its own)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from mapping.config_profiles import DEFAULT_PROFILE, get_profile, profile_names
from mapping.io.limits import MAX_T, MAX_UTTERANCE_CHARS, MIN_T
from server.corrections import CorrectionOut

SQLITE_MAX_INT = 2**63 - 1  # SQLite stores INTEGER as 8-byte signed; larger ints cannot be kept


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SessionCreate(_Body):
    particles: int = Field(10, ge=1, le=200, description="particle count (paper: 10)")
    seed: int = Field(0, ge=0, le=SQLITE_MAX_INT, description="random seed: same seed and events, same map")
    language: bool = Field(True, description="parse utterances with mapping.language when it is available")
    name: str = Field("", max_length=200)
    profile: str = Field(DEFAULT_PROFILE, description="named config profile the session maps with ("
                         + ", ".join(profile_names()) + "; docs/config.md, \"Profiles\"): 'robust' for real SLAM logs")

    @field_validator("profile")
    @classmethod
    def _a_profile(cls, name: str) -> str:
        return get_profile(name).name  # UnknownProfile (a ValueError) names the value and the valid ones


SessionState = Literal["stored", "empty", "mapping", "ready", "finished", "error"]


class SessionOut(BaseModel):
    id: str
    name: str
    created: float
    particles: int
    seed: int
    language: bool
    profile: str = Field(DEFAULT_PROFILE, description="the config profile it maps with (extension)")
    odometry_delay_s: float | None = Field(
        None, description="the laser-odometry delay (s) a log job estimated from the session's first upload, which "
        "it maps with (a profile with nodes.odometry_delay_auto, docs/rest-api.md); null when none was (extension)")
    state: SessionState
    events: int = Field(description="records stored (the next seq)")
    applied: int = Field(description="records applied to the mapper so far")
    nodes: int
    regions: int
    error: str | None = None


class EventBatch(_Body):
    events: list[dict[str, Any]] = Field(description="tour-log event records (tour-log.md)")
    seq: int = Field(ge=0, description="sequence number of the batch's first event")


class EventsAccepted(BaseModel):
    accepted: int
    next_seq: int
    duplicate: bool = Field(False, description="the batch had been applied before; acknowledged again")


class UtteranceIn(_Body):
    text: str = Field(min_length=1, max_length=MAX_UTTERANCE_CHARS)
    t: float | None = Field(
        None, allow_inf_nan=False, ge=MIN_T, le=MAX_T,
        description="default: the latest event's time; bounded like every event's t (mapping.io.limits)",
    )


class RegionSummary(BaseModel):
    region: int
    nodes: int
    category: dict[str, float]
    labels: dict[str, float]
    top_category: str
    top_label: str


class RegionChange(BaseModel):
    """One region's largest move of a reply: its label or category ``name`` went ``before`` → ``after``."""

    region: int
    kind: Literal["label", "category"] = Field(
        description="label: what the place is called (kitchen); category: what kind of place it is (lounge)"
    )
    name: str
    before: float
    after: float
    new: bool = Field(False, description="the region did not exist before (before = a uniform distribution)")


class UtteranceOut(BaseModel):
    seq: int
    t: float
    parse: dict[str, Any] | None = Field(description="mapping.language's parse (model_dump), or null")
    understood: bool
    reason: str | None = Field(None, description="why it was not understood (or why no parse exists)")
    regions_changed: list[int]
    region: RegionSummary | None = Field(None, description="the robot's region after the utterance")
    utterance: int | None = Field(
        None, description="its index among the session's utterances, from 0 (DELETE .../utterances/{index} takes it back)"
    )
    changes: list[RegionChange] = Field(
        default_factory=list, description="the regions whose label or category moved most, with before and after"
    )
    message: str = Field("", description="the reply in words: what changed, or why it was not understood")
    correction: CorrectionOut | None = Field(
        None, description='"no, this is the lab", "this is not the kitchen": stored as this correction of the robot\'s '
                          "region, not as an utterance (DELETE .../corrections/{index} undoes it)",
    )


class ClauseGroundingOut(BaseModel):
    label: str | None = Field(description="the label the clause named (resolved to the vocabulary), or null")
    regions: dict[str, float] = Field(description="referent region id -> P(the description holds there)")
    skipped: str | None = Field(None, description="why the clause attached nothing (unknown_label, ...)")


class UtteranceRecord(BaseModel):
    utterance: int = Field(description="index among the session's utterances, from 0")
    t: float
    text: str
    node: int = Field(description="the newest node when it was said (-1: before the first node, not grounded)")
    parse: dict[str, Any] | None
    understood: bool
    reason: str | None = None
    message: str = Field("", description="a sentence for a rejection (with an example), else empty")
    withdrawn: bool = Field(description="taken back (DELETE .../utterances/{index} or a withdraw event)")
    grounding: list[ClauseGroundingOut] | None = Field(
        description="per clause, the ML particle's referent regions; null when it was not grounded"
    )


class WithdrawOut(BaseModel):
    seq: int = Field(description="the stored withdraw record's sequence number")
    t: float
    utterance: int
    regions_changed: list[int] = Field(description="regions whose label distribution moved (ML particle)")
    changes: list[RegionChange] = Field(default_factory=list, description="as in the utterance answer")
    message: str = ""


class FileStored(BaseModel):
    file: str


class JobCreated(BaseModel):
    job: str
    events_url: str = Field(description="SSE progress stream, with a signed ticket")


class JobOut(BaseModel):
    id: str
    kind: str
    session: str | None
    state: Literal["queued", "running", "done", "failed", "cancelled"]
    progress: float
    error: str | None
    events_url: str
    # Extensions (the jobs list of the web page shows them).
    created: float | None = Field(None, description="Unix time the job was created")
    filename: str | None = Field(None, description="the uploaded (or simulated) file's name")
    path: str | None = Field(None, description="a communities job's server-side route, relative to the data root")
    settings: dict[str, Any] | None = Field(None, description="a communities job's chosen UrbanConfig fields")
    stage: str | None = Field(
        None, description="a log job's step when it has more than one: 'estimating the odometry delay…' (a session "
        "whose profile estimates it from the upload), then 'mapping'")
    skipped_frames: list[str] | None = Field(
        None, description="a log job's camera frames that did not decode, skipped (file, topic#index or line, field)")


class Place(BaseModel):
    nodes: list[int] = Field(description="the region's nodes: a place is a node set, pooled over the particles")
    p: float = Field(description="Σ_i w_i P_i(label | this region) over the particles holding it")
    support: float = Field(description="Σ_i w_i of the particles holding this region")
    centre: list[float] = Field(description="[x, y]: the weighted mean of its nodes' positions in those particles")
    region: int | None = Field(description="its id in the most probable hypothesis's map, null when not a region there")


class WhereAnswer(BaseModel):
    label: str
    regions: list[dict[str, Any]] = Field(description="the ML particle's regions ranked by p(label), each with its centre")
    places: list[Place] = Field(description="places ranked by probability mass over all particles (mapping.uncertainty)")
    evidence: bool = Field(description="some utterance is grounded as a label factor naming the label")
    heard: int = Field(description="how many live utterances name it (in some particle)")
    answer: str = Field(description="one sentence for a person, saying when there is no evidence for the label")


class RegionBelief(BaseModel):
    nodes: list[int]
    p: float = Field(description="Σ_i w_i over the particles whose region of the node is this node set")
    region: int | None = Field(description="its id in the most probable hypothesis's map, or null")
    category: dict[str, float] = Field(description="averaged over those particles by weight")
    labels: dict[str, float]
    top_category: str
    top_label: str


class RegionDistribution(BaseModel):
    node: int = Field(description="the node asked about: the newest one, where the robot is")
    regions: list[RegionBelief] = Field(description="most probable first; p sums to 1")
    answer: str


class FactorEffect(BaseModel):
    """The region's posterior with every factor minus the one the semantic layer computes without this factor."""

    category: dict[str, float] = Field(description="change in P(category) per category")
    labels: dict[str, float] = Field(description="change in P(label) per label (a label one side lacks counts 0 there)")
    top_category: str = Field(description="the region's most probable category (with every factor)")
    top_category_log_odds: float = Field(description="change in log(p / (1 - p)) of top_category")
    top_label: str
    top_label_log_odds: float = Field(description="change in log(p / (1 - p)) of top_label")


class LabelFactorOut(BaseModel):
    node: int
    word: str
    p: float = Field(description="P(Φ = 1): the grounding's correspondence probability on this node")
    place: bool = Field(description="a place label (egocentric, about the place where it was said)")


class ProvenanceFactor(BaseModel):
    kind: Literal["utterance", "appearance", "correction"]
    effect: FactorEffect
    # utterance factors (and a rename correction's, with "correction" in place of "utterance")
    key: str | None = None
    utterance: int | None = Field(None, description="the utterance's index (as in DELETE .../utterances/{index})")
    correction: int | None = Field(None, description="a rename's index (as in DELETE .../corrections/{index})")
    text: str | None = None
    parse: str | None = Field(None, description="the parse kind: egocentric or allocentric")
    grounding_probability: float | None = Field(None, description="the largest P(Φ = 1) of its factors in the region")
    grounding: list[LabelFactorOut] | None = Field(None, description="its label factors on the region's nodes")
    # appearance factors
    source: str | None = Field(None, description="laser or camera")
    node: int | None = None
    builtin: bool | None = Field(None, description="the built-in classifier (false: a tour appearance event)")


class RegionProvenance(BaseModel):
    region: int
    particle: int = Field(description="the ML particle's id (region ids are its own)")
    nodes: list[int]
    category: dict[str, float] = Field(description="the region's category posterior")
    labels: dict[str, float] = Field(description="the region's label posterior")
    factors: list[ProvenanceFactor] = Field(description="utterances (node order) then classifier outputs (node, source)")


class HypothesisDiff(BaseModel):
    regions_only_here: list[int] = Field(description="regions (ids of this map) whose node set is no region of the top map")
    regions_only_in_top: list[int] = Field(description="regions of the top map whose node set is no region here")
    joined: list[dict[str, Any]] = Field(description='{"region", "top_regions"}: a region here spanning several top regions')
    divided: list[dict[str, Any]] = Field(description='{"top_region", "regions"}: a top region spread over several here')
    closures_only_here: list[tuple[int, int]] = Field(description="accepted region edges (closures) only here, in this map's ids")
    closures_only_in_top: list[tuple[int, int]] = Field(description="accepted region edges only in the top map, in its ids")


class Hypothesis(BaseModel):
    probability: float = Field(description="Σ of the normalised weights of the particles holding this topology")
    particles: list[int]
    representative: int = Field(description="the particle whose poses the map shows (highest cumulative log-weight)")
    holds_ml: bool = Field(description="the ML particle (GET .../map) is among them")
    map: dict[str, Any] = Field(description="a semantic-map document (semantic-map.md) conditioned on this topology")
    diff: HypothesisDiff = Field(description="against the most probable hypothesis (the first)")


class HypothesesAnswer(BaseModel):
    k: int
    distinct: int = Field(description="distinct topologies among all particles")
    total_probability: float = Field(description="Σ probability of the hypotheses shown (at most 1)")
    hypotheses: list[Hypothesis]


class QuestionIn(_Body):
    text: str = Field(min_length=1, max_length=MAX_UTTERANCE_CHARS)


class QuestionAnswer(BaseModel):
    text: str
    kind: Literal["where_is", "which_region"]
    label: str | None
    answer: str = Field(description="one sentence with the probability over all particles")
    where: WhereAnswer | None = None
    region: RegionDistribution | None = None


class LoginIn(_Body):
    token: str = Field(min_length=1)


class TicketIn(_Body):
    scope: str = Field(min_length=1, max_length=200, description="'job:<id>' or 'viewer:<session id>'")


class TicketOut(BaseModel):
    ticket: str
    expires: int
