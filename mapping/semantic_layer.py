"""The seam between the topology filter and the semantic layer S of each particle (eq. 4, §IV-C).

The particle filter only talks to a :class:`SemanticLayer`: it reports nodes, appearance
observations, splits and merges, and asks for each region's category and label
distributions (the label distribution feeds the semantic edge prior, eq. 10-11).
:class:`UniformSemantics` is the layer with no evidence at all: every distribution uniform.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from typing import Protocol

import numpy as np
from numpy.typing import NDArray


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


class SemanticLayer(Protocol):
    """What the particle filter needs from a particle's semantic layer."""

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


class UniformSemantics:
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
