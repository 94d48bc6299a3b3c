"""From a noun phrase of the parse to a label value of the semantic layer (ICRA 2014 §IV-C.2 label factor).

The phrase is matched to the vocabulary by, in order: the whole phrase, the semantic model's synonym
table, the longest vocabulary label inside the phrase ("the big conference room"), then a small
curated table of room words outside the vocabulary, each tied to its closest category (the paper's
"limited subset of labels associated with each region category"). A word reached through that table
is observed as that category's first label, with a warning: the semantic layer's label set is fixed
by its model file, so a truly new label value would need the layer to grow one (issue 5 asks for
that; here the word is tied to its category instead — a stated deviation).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import numpy as np
from numpy.typing import NDArray

from mapping.semantic_layer import SemanticLayer

log = logging.getLogger(__name__)

#: Room words outside the default vocabulary → closest default category (curated by hand).
NEAREST_CATEGORY: dict[str, str] = {
    "cafeteria": "lounge", "canteen": "lounge", "dining room": "lounge", "dining hall": "lounge",
    "kitchenette": "lounge", "pantry": "lounge", "common room": "lounge", "living room": "lounge",
    "gym": "lounge", "sitting area": "lounge", "waiting room": "lounge", "tea room": "lounge",
    "boardroom": "conference_room", "board room": "conference_room", "seminar room": "conference_room",
    "classroom": "conference_room", "auditorium": "conference_room", "meeting area": "conference_room",
    "foyer": "elevator_lobby", "entrance": "elevator_lobby", "entrance hall": "elevator_lobby",
    "reception": "elevator_lobby", "elevator": "elevator_lobby", "elevators": "elevator_lobby",
    "lift": "elevator_lobby", "exit": "elevator_lobby", "stairs": "elevator_lobby", "stairwell": "elevator_lobby",
    "passage": "hallway", "passageway": "hallway", "aisle": "hallway", "hall way": "hallway",
    "server room": "lab", "machine room": "lab", "research lab": "lab", "robot lab": "lab", "studio": "lab",
    "cubicle": "office", "workspace": "office", "library": "office", "copy room": "office",
    "printer room": "office", "mail room": "office", "den": "office", "bedroom": "office",
}


@dataclass(frozen=True)
class ResolvedLabel:
    label: str  # a label value of the semantic layer
    index: int
    via: str  # "vocabulary", "synonym", "contained", "nearest_category"


def _label_index(layer: SemanticLayer, word: str) -> int | None:
    model = getattr(layer, "model", None)
    if model is not None and hasattr(model, "label_index"):
        return model.label_index(word)
    return layer.labels.index(word) if word in layer.labels else None


def resolve_label(layer: SemanticLayer, phrase: str) -> ResolvedLabel | None:
    """The label value a phrase names, or ``None`` (not a place word we know)."""
    phrase = " ".join(phrase.lower().split())
    idx = _label_index(layer, phrase)
    if idx is not None:
        via = "vocabulary" if phrase in layer.labels else "synonym"
        return ResolvedLabel(layer.labels[idx], idx, via)
    words = phrase.split()
    for n in range(len(words) - 1, 0, -1):  # longest sub-phrase first
        for i in range(len(words) - n + 1):
            sub = " ".join(words[i:i + n])
            idx = _label_index(layer, sub)
            if idx is not None:
                return ResolvedLabel(layer.labels[idx], idx, "contained")
    for n in range(len(words), 0, -1):
        for i in range(len(words) - n + 1):
            cat = NEAREST_CATEGORY.get(" ".join(words[i:i + n]))
            if cat is not None and cat in layer.categories:
                label = _category_words(layer, cat)[0]
                log.warning("label %r is not in the vocabulary: observed as %r (category %s)", phrase, label, cat)
                return ResolvedLabel(label, layer.labels.index(label), "nearest_category")
    return None


@lru_cache(maxsize=1)
def _default_categories() -> dict[str, list[str]]:
    text = resources.files("mapping").joinpath("data/default_vocabulary.json").read_text()
    return {k: list(v) for k, v in json.loads(text)["categories"].items()}


def _category_words(layer: SemanticLayer, category: str) -> list[str]:
    """The words of ``category``: the layer's model file when it has one, else the shipped vocabulary."""
    cats = getattr(getattr(layer, "model", None), "categories", None)
    if isinstance(cats, dict) and category in cats:
        return list(cats[category])
    return _default_categories()[category]


def cooccurrence(layer: SemanticLayer) -> NDArray[np.float64]:
    """(L, L) P(heard word | Λ) with Φ = 1: the model's table, or 1 / 0.5 / 0.01 for self / synonym / other."""
    model = getattr(layer, "model", None)
    if model is not None and hasattr(model, "cooccurrence"):
        return np.asarray(model.cooccurrence)
    labels = list(layer.labels)
    m = np.full((len(labels), len(labels)), 0.01)
    for cat in layer.categories:
        idx = [labels.index(w) for w in _category_words(layer, cat) if w in labels]
        m[np.ix_(idx, idx)] = 0.5
    np.fill_diagonal(m, 1.0)
    return m / m.sum(axis=1, keepdims=True)
