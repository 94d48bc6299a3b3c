"""The semantic-map contract (``shared/spec/semantic-map.md``) as strict pydantic v2 models.

A :class:`SemanticMap` is the maximum-likelihood particle's semantic graph: nodes with their
optimised poses, regions with full normalised ``category`` and ``labels`` distributions, the
region adjacency as sorted unordered pairs, and a summary of every particle. Construction
validates the whole document; :func:`read_map` / :meth:`SemanticMap.from_json` turn any problem
into an :class:`~mapping.errors.InputError` that names the file and the field
(``map.json: regions[2].category: sums to 0.9, not 1``).

The JSON round trip is exact: floats are written in their shortest round-trip form and key order
is fixed, so ``from_json(m.to_json()) == m`` and ``from_json(s).to_json() == s`` for a written ``s``.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (AfterValidator, BaseModel, ConfigDict, Field, SerializerFunctionWrapHandler, ValidationError,
                      model_serializer, model_validator)

from mapping.errors import InputError

SCHEMA = "semmap.semantic-map/1"
DEFAULT_FRAME = "odom at the first node"
#: How far a distribution's total may stray from 1 (float round-off of a normalised factor-graph marginal).
DISTRIBUTION_TOLERANCE = 1e-6

Finite = Annotated[float, Field(allow_inf_nan=False)]
NonNegInt = Annotated[int, Field(ge=0)]


class MapConsistencyError(ValueError):
    """A cross-field inconsistency; carries the dotted path of the offending field."""

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


def _check_distribution(d: Mapping[str, float]) -> dict[str, float]:
    if not d:
        raise ValueError("empty distribution")
    for k, v in d.items():
        if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
            raise ValueError(f"{k!r} is not a finite number")
        if v < 0.0:
            raise ValueError(f"{k!r} has negative mass {v!r}")
    total = math.fsum(d.values())
    if abs(total - 1.0) > DISTRIBUTION_TOLERANCE:
        raise ValueError(f"sums to {total!r}, not 1 (tolerance {DISTRIBUTION_TOLERANCE:g})")
    return {str(k): float(v) for k, v in d.items()}


#: A category or label distribution: non-empty, finite, non-negative masses summing to 1 (the one rule for both the
#: regions and the candidate regions).
Distribution = Annotated[dict[str, float], AfterValidator(_check_distribution)]


def normalised_distribution(masses: Mapping[str, float], *, min_mass: float = 0.0) -> dict[str, float]:
    """Drop entries with mass ``<= min_mass`` (relative to the total), renormalise, keep key order.

    For writers: ``labels`` keeps only labels of non-negligible mass, and must still sum to 1.
    """
    total = math.fsum(max(0.0, float(v)) for v in masses.values())
    if total <= 0.0 or not math.isfinite(total):
        raise ValueError("distribution has no positive finite mass")
    kept = {k: float(v) / total for k, v in masses.items() if float(v) / total > min_mass}
    t2 = math.fsum(kept.values())
    return {k: v / t2 for k, v in kept.items()}


class MapNode(_Strict):
    """A topology node: the first scan after 1 m of travel; ``pose`` is the optimised mean in the map frame."""

    id: NonNegInt
    t: Finite
    pose: tuple[Finite, Finite, Finite]
    region: NonNegInt


class MapRegion(_Strict):
    """A region R_α = {n_1..n_m} with the factor graph's marginals over its type C_r and labels Λ_r."""

    id: NonNegInt
    nodes: list[NonNegInt] = Field(min_length=1)
    category: Distribution
    labels: Distribution

    def most_likely_category(self) -> str:
        """The category of highest probability (first in key order on ties)."""
        return max(self.category, key=lambda k: self.category[k])


class MapCandidateRegion(_Strict):
    """**Extension** (``language.candidate_regions``, docs/language.md): a room the laser saw through a doorway but
    no node stands in, with the category and label beliefs its allocentric descriptions give it (category prior,
    no appearance). Not a region: it has no id among ``regions``, no nodes and no edges."""

    centroid: tuple[Finite, Finite]
    area: Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
    extent: tuple[Finite, Finite, Finite, Finite]  # x_min, y_min, x_max, y_max (map frame)
    category: Distribution
    labels: Distribution

    @model_validator(mode="after")
    def _ordered(self) -> MapCandidateRegion:
        x0, y0, x1, y1 = self.extent
        if x0 > x1 or y0 > y1:
            raise ValueError(f"extent {self.extent!r} is not (x_min, y_min, x_max, y_max)")
        return self


class ParticleSummary(_Strict):
    """One particle: stable id, normalised weight, cumulative log-weight, region count."""

    id: NonNegInt
    weight: Annotated[float, Field(ge=0.0, le=1.0 + DISTRIBUTION_TOLERANCE, allow_inf_nan=False)]
    log_weight: Finite
    regions: NonNegInt


class Provenance(_Strict):
    """What produced the map: software version, seed, particle count, the full config, input digest."""

    version: str = Field(min_length=1)
    seed: int
    particles: Annotated[int, Field(ge=1)]
    config: dict[str, Any]
    input: str = Field(pattern=r"^sha256:[0-9a-f]{64}$")


class SemanticMap(_Strict):
    """The whole output document of a mapping session (schema ``semmap.semantic-map/1``)."""

    schema_: Literal["semmap.semantic-map/1"] = Field("semmap.semantic-map/1", alias="schema")
    frame: str = DEFAULT_FRAME
    provenance: Provenance
    nodes: list[MapNode]
    regions: list[MapRegion]
    region_edges: list[tuple[NonNegInt, NonNegInt]]
    particles: list[ParticleSummary]
    #: extension (``language.candidate_regions``): written only when non-empty, so a map without candidates is
    #: the contract's document byte for byte
    candidate_regions: list[MapCandidateRegion] = Field(default_factory=list)

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    @model_serializer(mode="wrap")
    def _without_empty_extension(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """Every dump (``to_dict``, ``model_dump``, ``model_dump_json``) leaves ``candidate_regions`` out when it is
        empty: a map without candidates is the contract's document."""
        out: dict[str, Any] = handler(self)
        if not self.candidate_regions:
            out.pop("candidate_regions", None)
        return out

    @model_validator(mode="after")
    def _consistent(self) -> SemanticMap:
        for field, reason in _problems(self):
            raise MapConsistencyError(field, reason)
        return self

    # -- convenience -------------------------------------------------------------------------
    def node_regions(self) -> dict[int, int]:
        """Node id → region id."""
        return {n.id: n.region for n in self.nodes}

    def region(self, region_id: int) -> MapRegion:
        for r in self.regions:
            if r.id == region_id:
                return r
        raise KeyError(region_id)

    # -- JSON --------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return self.model_dump(mode="json", by_alias=True)

    def to_json(self, *, indent: int | None = 2) -> str:
        """Deterministic JSON text (floats by ``repr``, key order of the contract)."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False) + "\n"

    @classmethod
    def from_json(cls, text: str, *, source: str = "<map>") -> SemanticMap:
        """Parse and validate; any problem raises :class:`InputError` naming ``source`` and the field."""
        try:
            obj = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(source, exc.lineno, "", f"not valid JSON ({exc.msg} at column {exc.colno})") from None
        return cls.from_dict(obj, source=source)

    @classmethod
    def from_dict(cls, obj: Any, *, source: str = "<map>") -> SemanticMap:
        try:
            return cls.model_validate(obj)
        except ValidationError as exc:
            field, reason = _first_error(exc)
            raise InputError(source, 0, field, reason) from None


def exported_first(particles: Iterable[ParticleSummary]) -> list[ParticleSummary]:
    """The contract's particle order: the exported one (highest cumulative log-weight, ties to the
    lowest id) first, then the others by id."""
    ps = sorted(particles, key=lambda p: p.id)
    if not ps:
        return ps
    best = min(ps, key=lambda p: (-p.log_weight, p.id))
    return [best, *(p for p in ps if p is not best)]


def _problems(m: SemanticMap) -> Iterable[tuple[str, str]]:
    """Cross-field checks of the contract, as ``(field, reason)``, in document order."""
    node_index: dict[int, int] = {}
    for i, n in enumerate(m.nodes):
        if n.id in node_index:
            yield f"nodes[{i}].id", f"duplicate node id {n.id} (also nodes[{node_index[n.id]}])"
        node_index[n.id] = i
    region_index: dict[int, int] = {}
    for j, r in enumerate(m.regions):
        if r.id in region_index:
            yield f"regions[{j}].id", f"duplicate region id {r.id} (also regions[{region_index[r.id]}])"
        region_index[r.id] = j
    for i, n in enumerate(m.nodes):
        if n.region not in region_index:
            yield f"nodes[{i}].region", f"region {n.region} is not in regions"
    owner: dict[int, int] = {}
    for j, r in enumerate(m.regions):
        for k, nid in enumerate(r.nodes):
            if nid not in node_index:
                yield f"regions[{j}].nodes[{k}]", f"node {nid} is not in nodes"
                continue
            if nid in owner:
                yield f"regions[{j}].nodes[{k}]", f"node {nid} is already in region {owner[nid]}"
            owner[nid] = r.id
            if m.nodes[node_index[nid]].region != r.id:
                yield (
                    f"regions[{j}].nodes[{k}]",
                    f"node {nid} says region {m.nodes[node_index[nid]].region}, not {r.id}",
                )
    for i, n in enumerate(m.nodes):
        if n.id not in owner:
            yield f"nodes[{i}].region", f"node {n.id} is listed by no region"
    prev: tuple[int, int] | None = None
    for e, (a, b) in enumerate(m.region_edges):
        if a >= b:
            yield f"region_edges[{e}]", f"[{a}, {b}] is not an unordered pair written [min, max]"
        for side, rid in ((0, a), (1, b)):
            if rid not in region_index:
                yield f"region_edges[{e}][{side}]", f"region {rid} is not in regions"
        if prev is not None and (a, b) <= prev:
            yield f"region_edges[{e}]", f"[{a}, {b}] is out of order or repeated after {list(prev)}"
        prev = (a, b)
    yield from _particle_problems(m)


def _particle_problems(m: SemanticMap) -> Iterable[tuple[str, str]]:
    ps = m.particles
    if not ps:
        yield "particles", "lists no particle"
        return
    seen: set[int] = set()
    for i, p in enumerate(ps):
        if p.id in seen:
            yield f"particles[{i}].id", f"duplicate particle id {p.id}"
        seen.add(p.id)
    total = math.fsum(p.weight for p in ps)
    if abs(total - 1.0) > DISTRIBUTION_TOLERANCE:
        yield "particles", f"weights sum to {total!r}, not 1"
    if len(ps) != m.provenance.particles:
        yield "particles", f"lists {len(ps)} particles but provenance.particles is {m.provenance.particles}"
    best = min(ps, key=lambda p: (-p.log_weight, p.id))
    if best is not ps[0]:
        yield "particles[0]", f"particle {ps[0].id} is not the exported one (highest log_weight, lowest id): {best.id}"
    if ps[0].regions != len(m.regions):
        yield "particles[0].regions", f"is {ps[0].regions} but the map has {len(m.regions)} regions"


def _first_error(exc: ValidationError) -> tuple[str, str]:
    err = exc.errors(include_url=False)[0]
    original = (err.get("ctx") or {}).get("error")
    if isinstance(original, MapConsistencyError):
        return original.field, original.reason
    field = _dotted(err["loc"])
    if err["type"] == "missing":
        return field, "missing"
    msg = err["msg"]
    return field, msg.removeprefix("Value error, ")


def _dotted(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + ("schema" if part == "schema_" else str(part))
    return out


def read_map(path: str | Path) -> SemanticMap:
    """Read and validate a map JSON file; errors name the file and the field."""
    p = Path(path)
    return SemanticMap.from_json(p.read_text(), source=str(p))


def write_map(path: str | Path, semantic_map: SemanticMap) -> Path:
    """Write the map's deterministic JSON text; returns the path."""
    p = Path(path)
    p.write_text(semantic_map.to_json())
    return p


def input_digest(paths: Iterable[str | Path]) -> str:
    """``sha256:<hex>`` over the bytes of the given files in order (``provenance.input``)."""
    h = hashlib.sha256()
    for path in paths:
        with Path(path).open("rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return "sha256:" + h.hexdigest()
