"""From a noun phrase of the parse to a label value of the semantic layer (ICRA 2014 §IV-C.2 label factor).

The phrase is matched to the vocabulary by, in order: the whole phrase, the semantic model's synonym
table, the longest vocabulary label inside the phrase ("the big conference room"), then a small
curated table of room words outside the vocabulary (:data:`NEAREST_CATEGORY`), each tied to its
closest category (the paper's "limited subset of labels associated with each region category").

A word reached through that table is a NEW label value (issue 5; the tour-log contract's vocabulary
"accepts new words"): the phrase resolves to the word itself ("the cafeteria" → ``cafeteria``, not
``lounge``), and the first label factor that names it grows the layer's label set with the word as one
more label of its category (:meth:`FactorGraphSemantics.grow_label`, with a warning naming the word and
the category). The grown layer's marginals are exactly those of a model file listing the word under
that category from the start; later mentions ("the cafeteria is down the hall") resolve to the same
value through the vocabulary, and no mention adds a second one. The value lasts while some label factor
names it: withdrawing the only utterance that did drops it again. Resolving never changes the layer, so
particles given the same factors (replayed ones too) hold the same labels. Until a factor has named
it, the word has no label value of its own: as a landmark or in a referent prior it is weighed as its
category's first label (``ResolvedLabel.index``); a particle weight (``weigh_particles``,
:meth:`FactorGraphSemantics.label_log_likelihood`) scores it on a grown copy of the layer. A layer that
cannot grow (:class:`UniformSemantics`) observes the category's first label instead, as before. A word
whose category the model lacks is unknown.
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
from mapping.semantics.model import NEAREST_CATEGORY as _NEAREST_CATEGORY

log = logging.getLogger(__name__)

#: Room words outside the default vocabulary → closest default category (curated by hand; kept with the model,
#: which grows them as new label values).
NEAREST_CATEGORY = _NEAREST_CATEGORY


@dataclass(frozen=True)
class ResolvedLabel:
    label: str  # a label value of the semantic layer, or (via "new") the word a label factor will grow into one
    index: int  # its index in layer.labels; for "new", the index of its category's first label (until it grows)
    via: str  # "vocabulary", "synonym", "contained", "new" (a new label value), "nearest_category" (cannot grow)
    category: str | None = None  # for "new" and "nearest_category": the category the word is tied to


def _label_index(layer: SemanticLayer, word: str) -> int | None:
    if layer.model is not None:
        return layer.model.label_index(word)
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
                first = _category_words(layer, cat)[0]
                if layer.grow_label is not None:  # a label factor naming the word grows it (FactorGraphSemantics)
                    word = " ".join(words[i:i + n])
                    log.info("label %r is not in the vocabulary yet: new label value %r of category %s",
                             phrase, word, cat)
                    return ResolvedLabel(word, layer.labels.index(first), "new", cat)
                log.warning("label %r is not in the vocabulary: observed as %r (category %s)", phrase, first, cat)
                return ResolvedLabel(first, layer.labels.index(first), "nearest_category", cat)
    return None


@lru_cache(maxsize=1)
def _default_categories() -> dict[str, list[str]]:
    text = resources.files("mapping").joinpath("data/default_vocabulary.json").read_text()
    return {k: list(v) for k, v in json.loads(text)["categories"].items()}


def _category_words(layer: SemanticLayer, category: str) -> list[str]:
    """The words of ``category``: the layer's model file when it has one, else the shipped vocabulary."""
    if layer.model is not None and category in layer.model.categories:
        return list(layer.model.categories[category])
    return _default_categories()[category]


def cooccurrence(layer: SemanticLayer) -> NDArray[np.float64]:
    """(L, L) P(heard word | Λ) with Φ = 1: the model's table, or 1 / 0.5 / 0.01 for self / synonym / other."""
    if layer.model is not None:
        return np.asarray(layer.model.cooccurrence)
    labels = list(layer.labels)
    m = np.full((len(labels), len(labels)), 0.01)
    for cat in layer.categories:
        idx = [labels.index(w) for w in _category_words(layer, cat) if w in labels]
        m[np.ix_(idx, idx)] = 0.5
    np.fill_diagonal(m, 1.0)
    return m / m.sum(axis=1, keepdims=True)
