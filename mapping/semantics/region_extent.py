"""The region extent cue: how much free space a region's scans see, as a likelihood factor on its category C_r.

Not in ICRA 2014 (a deviation, docs/semantic-layer.md "Region extent cue"). The paper's factor graph (Fig. 4) reaches
C_r only through the appearance factors P(a_n | C_r) (§IV-C.1) and the label factor ψ(C, Λ) (§IV-C.2). The
appearance classes (room, hallway, open area) do not tell an office from a conference room, lounge or lab: a region
read as ``room`` gets office 0.27 / elevator lobby 0.26 / conference room 0.25 however many nodes agree
(benchmarks/results/notes/laser-classifier.md). Room size does: offices are the small rooms of a floor
(``mapping.simulation.ipa_floor.categorise_rooms`` names the rooms of at least twice the median area conference
rooms, lounges or labs). This module adds one region-level observation s_r to the graph, an extra factor
P(s_r | C_r) on C_r beside the appearance factor:

- each node's **extent** e_n is the free-space area of its scan (the fan of its ranges, clipped at ``clip`` m,
  invalid ranges counted at ``clip``), scaled to a 180° field of view, m² (:func:`scan_extent`);
- the region's s_r is the bin of the median e_n over its nodes (the median: a node at the door sees down the
  corridor);
- P(s_r | C_r) is a table fitted on training floors (``mapping/data/region_extent_cue.json``,
  ``benchmarks/mapping/fit_region_extent_cue.py``), and the factor the layer uses is that table's row for s_r with its
  ratios clipped to ``max_ratio`` (:func:`extent_log_factor`), so it never says more than ``max_ratio``× between two
  categories;
- a region with a heard label (a place label, or region labels whose message into C_r spans at least
  :data:`HEARD_LABEL_RATIO`) gets no cue factor: the cue can never outweigh a heard label, alone or together with
  the appearance factor (at ``max_ratio`` 4 the two together can say 15× against a lab: as much as one label).
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

FloatArray = NDArray[np.float64]

#: A region whose label factors say at least this many times between two categories holds a heard label (one "this
#: is the office" at ρ 0.8 says ≈ 16×, an allocentric clause at ρ 0.3 ≈ 4×): the cue leaves such a region out.
HEARD_LABEL_RATIO = 8.0


class RegionExtentCue(BaseModel):
    """P(s_r | C_r): category → extent bin → probability, bins split at ``edges`` (m², ascending)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    schema_: str = Field("semmap.region-extent-cue/1", alias="schema")
    clip: float = Field(8.0, gt=0.0, description="ranges are clipped at this many metres before the fan area")
    edges: list[float] = Field(description="bin edges of the region's median node extent, m², ascending")
    table: dict[str, list[float]] = Field(description="category → P(bin | category), len(edges) + 1 bins")
    provenance: dict[str, object] = Field(default_factory=dict, description="how the table was made")

    @model_validator(mode="after")
    def _check(self) -> RegionExtentCue:
        if any(b <= a for a, b in zip(self.edges, self.edges[1:])) or not self.edges:
            raise ValueError("edges: must be non-empty and strictly ascending")
        for c, row in self.table.items():
            if len(row) != len(self.edges) + 1 or min(row) <= 0.0 or abs(sum(row) - 1.0) > 1e-3:
                raise ValueError(f"table.{c}: needs {len(self.edges) + 1} positive probabilities summing to 1")
        return self

    def bin_of(self, extent: float) -> int:
        return int(np.searchsorted(np.asarray(self.edges), extent, side="right"))


def scan_extent(ranges: FloatArray, angle_increment: float, range_min: float, clip: float) -> float:
    """The free-space area (m²) of the fan of ``ranges`` clipped at ``clip`` (ranges that are not finite or below
    ``range_min``, i.e. no return, count as ``clip``), scaled to a 180° field of view."""
    r = np.asarray(ranges, np.float64)
    r = np.where(np.isfinite(r) & (r > range_min), np.minimum(r, clip), clip)
    if r.size < 2:
        return 0.0
    dtheta = abs(float(angle_increment))
    area = 0.5 * float(np.sum(r[:-1] * r[1:])) * np.sin(dtheta)
    return area * np.pi / max(dtheta * (r.size - 1), 1e-9)


def extent_log_factor(cue: RegionExtentCue, categories: tuple[str, ...], extents: list[float],
                      log_max_ratio: float) -> FloatArray:
    """log P(s_r | C) for every C of ``categories`` (a category the table lacks: the rows' mean), s_r the bin of the
    median of ``extents``, clipped from below at max − ``log_max_ratio``; zeros (no factor) without extents."""
    if not extents:
        return np.zeros(len(categories))
    b = cue.bin_of(float(np.median(extents)))
    mean = float(np.mean([row[b] for row in cue.table.values()]))
    logs = np.log(np.array([cue.table[c][b] if c in cue.table else mean for c in categories]))
    return np.maximum(logs, float(logs.max()) - log_max_ratio) - float(logs.max())


def load_region_extent_cue(path: str | Path | None) -> RegionExtentCue:
    """The cue table at ``path``; ``None`` or ``"builtin"``: the shipped ``mapping/data/region_extent_cue.json``."""
    if path is None or path == "builtin":
        return _builtin()
    return RegionExtentCue.model_validate(json.loads(Path(path).read_text()))


@lru_cache(maxsize=1)
def _builtin() -> RegionExtentCue:
    text = resources.files("mapping").joinpath("data/region_extent_cue.json").read_text()
    return RegionExtentCue.model_validate(json.loads(text))
