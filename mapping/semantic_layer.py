"""The seam between the topology filter and the semantic layer S of each particle (eq. 4, §IV-C).

The particle filter only talks to a :class:`SemanticLayer`: it reports nodes, appearance
observations, splits and merges, and asks for each region's category and label
distributions (the label distribution feeds the semantic edge prior, eq. 10-11).
:class:`SemanticCapabilities` lists what a layer may offer beyond that, each None where it has none.
:class:`UniformSemantics` is the layer with no evidence at all: every distribution uniform.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Sequence
from functools import lru_cache
from importlib import resources
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from mapping.semantics.model import SemanticModel
    from mapping.semantics.region_extent import RegionExtentCue

FloatArray = NDArray[np.float64]


@lru_cache(maxsize=1)
def default_vocabulary() -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(categories, labels) of the shipped vocabulary; labels are every category's names, in file order."""
    text = resources.files("mapping").joinpath("data/default_vocabulary.json").read_text()
    data = json.loads(text)
    cats = tuple(data["categories"])
    labels: list[str] = []
    for words in data["categories"].values():
        for w in words:
            if w not in labels:
                labels.append(w)
    return cats, tuple(labels)


class SemanticCapabilities(Protocol):
    """The optional capabilities of a semantic layer: each is None where the layer has none, and a caller checks for
    None before it uses one. This is the one list of them; a layer class that subclasses this one inherits the Nones
    and defines what it has (:class:`UniformSemantics` has none, :class:`~mapping.semantics.FactorGraphSemantics`
    all of them)."""

    #: The semantic model file the layer's factors come from (categories, labels, tables).
    model: SemanticModel | None = None
    #: ``semantics.appearance_correlation_length``: the layer wants each node's position (``observe_position``).
    appearance_correlation_length: float | None = None
    #: ``semantics.region_extent_cue``: the layer wants each node's scan extent (``observe_extent``).
    region_extent_cue: RegionExtentCue | None = None
    #: ``observe_place_label(node, label, correspondence, *, key)``: a label on the place at ``node`` itself.
    observe_place_label: Callable[..., None] | None = None
    #: ``observe_builtin(node, source, probs, *, confusion)``: a built-in classifier's output, kept apart.
    observe_builtin: Callable[..., None] | None = None
    #: ``uses_builtin(source)``: False once the layer has external evidence of ``source``.
    uses_builtin: Callable[[str], bool] | None = None
    #: ``node_evidence(node)``: the node's own classifier outputs, log P over the appearance classes.
    node_evidence: Callable[[int], FloatArray] | None = None
    #: ``appearance_distribution(node)``: P(a_n | all evidence).
    appearance_distribution: Callable[[int], FloatArray] | None = None
    #: ``unvisited_distributions(labels)``: (P(C), P(Λ)) of a place no node stands in.
    unvisited_distributions: Callable[[Sequence[tuple[str, float]]], tuple[FloatArray, FloatArray]] | None = None
    #: ``label_log_likelihood(node, label, correspondence)``: the label's predictive log-likelihood.
    label_log_likelihood: Callable[[int, str, float], float | None] | None = None
    #: ``heard_category_mass(nodes)``: category → Σ ρ of the label factors on ``nodes``.
    heard_category_mass: Callable[[Iterable[int]], dict[str, float]] | None = None
    #: ``grow_label(word, category)``: a new label value of ``category`` for a word outside the vocabulary.
    grow_label: Callable[[str, str], None] | None = None
    #: ``borrow(region, lender)``: ``region`` reads its beliefs with ``lender``'s (``regions.door_stay_peek_borrow``).
    borrow: Callable[[int, int], None] | None = None


class SemanticLayer(SemanticCapabilities, Protocol):
    """What the particle filter needs from a particle's semantic layer (and the optional capabilities of
    :class:`SemanticCapabilities`)."""

    categories: tuple[str, ...]
    labels: tuple[str, ...]

    def add_node(self, node: int, region: int) -> None: ...

    def observe_appearance(self, node: int, source: str, probs: dict[str, float]) -> None: ...

    def observe_label(self, node: int, label: str, correspondence: float, *, key: str) -> None:
        """A label observation λ_k with P(Φ_k = 1) = ``correspondence`` on the region holding ``node`` (§IV-C.2).

        The factor follows its node through splits and merges; ``key`` names it for :meth:`retract`."""
        ...

    def observe_not_label(self, node: int, label: str, correspondence: float, *, key: str) -> None:
        """"This is not the ``label``" with P(Φ_k = 1) = ``correspondence`` on the region holding ``node`` (a
        correction, mapping.corrections); listed by :meth:`label_factors` with P(Φ = 1) negated."""
        ...

    def retract(self, key: str) -> None:
        """Remove every factor added under ``key`` (a withdrawn utterance)."""
        ...

    def label_factors(self, key: str) -> tuple[tuple[bool, int, str, float], ...]:
        """The label factors held under ``key``: (place label?, node, word, P(Φ = 1)) each."""
        ...

    def split(self, region: int, new_region: int, moved: list[int]) -> None: ...

    def merge(self, keep: int, absorb: int) -> None: ...

    def category_distribution(self, region: int) -> NDArray[np.float64]: ...

    def label_distribution(self, region: int) -> NDArray[np.float64]: ...

    def label_span(self, region: int) -> float:
        """log(max/min) of the region's label factors' message into C_r (inf with a place label, 0 with none)."""
        ...

    def state_token(self) -> bytes:
        """Equal bytes for two layers only when every marginal and every later update is the same bit for bit
        (narration grounding is done once per distinct state and replayed on the others)."""
        ...

    def copy(self) -> SemanticLayer: ...


class UniformSemantics(SemanticCapabilities):
    """No semantic evidence: uniform category and label distributions for every region."""

    def __init__(self, categories: tuple[str, ...] | None = None, labels: tuple[str, ...] | None = None) -> None:
        cats, labs = default_vocabulary()
        self.categories = categories or cats
        self.labels = labels or labs
        self._cat = np.full(len(self.categories), 1.0 / len(self.categories))
        self._lab = np.full(len(self.labels), 1.0 / len(self.labels))

    def add_node(self, node: int, region: int) -> None:
        return None

    def observe_appearance(self, node: int, source: str, probs: dict[str, float]) -> None:
        return None

    def observe_label(self, node: int, label: str, correspondence: float, *, key: str) -> None:
        return None

    def observe_not_label(self, node: int, label: str, correspondence: float, *, key: str) -> None:
        return None

    def retract(self, key: str) -> None:
        return None

    def label_factors(self, key: str) -> tuple[tuple[bool, int, str, float], ...]:
        return ()

    def split(self, region: int, new_region: int, moved: list[int]) -> None:
        return None

    def merge(self, keep: int, absorb: int) -> None:
        return None

    def category_distribution(self, region: int) -> NDArray[np.float64]:
        return self._cat.copy()

    def label_distribution(self, region: int) -> NDArray[np.float64]:
        return self._lab.copy()

    def label_span(self, region: int) -> float:
        return 0.0  # no label factors

    def state_token(self) -> bytes:
        return repr((self.categories, self.labels)).encode()  # no other state

    def copy(self) -> UniformSemantics:
        return self  # stateless: sharing is safe
