"""The semantic model file: categories, labels, appearance classes and the factor tables (ICRA 2014 §IV-C, Fig. 4).

One pydantic document holds everything the per-region factor graph needs:

- ``categories``: category → its label words (the category–label factor ψ(C_r, Λ_r), §IV-C.2); either inline
  or taken from a vocabulary file (``vocabulary``, the simulator's format, resolved next to the model file);
- ``synonyms``: extra words → one of the labels (an utterance's word is mapped before it is observed);
- ``appearance_classes`` and ``category_appearance``: P(a_n | C_r), the category→appearance factor
  (§IV-C.1, "trained using annotated data"; here fitted by ``semmap train-semantics``);
- ``confusion``: per source (``laser``, ``camera``) P(l_n | a_n), true class → predicted class, the
  confusion-matrix factors between a_n and l_n / i_n;
- the label-factor constants (``label_association``, ``synonym_cooccurrence``).

A model grows new label values at run time (:meth:`SemanticModel.with_labels`): a room word outside the
vocabulary that :data:`NEAREST_CATEGORY` ties to a category becomes one more word of that category, so the
grown model is the one a file listing the word under that category would give (issue 5). The model itself is
never changed: growing returns a child model, memoised on its parent by the set of new words, so every layer
holding the same new words over the same model holds the same (immutable) child object, and two mappers never
see each other's words.

Malformed tables are rejected with an :class:`~mapping.errors.InputError` naming the field
(``category_appearance.lab.room``, ``confusion.laser.hallway``, ...).
"""

from __future__ import annotations

import json
import threading
from functools import cached_property, lru_cache
from importlib import resources
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from mapping.errors import InputError
from mapping.events import input_error_from_validation

FloatArray = NDArray[np.float64]
Table = dict[str, dict[str, float]]
_ROW_TOL = 1e-3
_GROW_LOCK = threading.Lock()

#: Room words outside the default vocabulary → closest default category (curated by hand). A word met here is
#: a new label value of that category (:meth:`SemanticModel.new_label_category`).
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


def _table_errors(name: str, table: Table, rows: tuple[str, ...], cols: tuple[str, ...]) -> None:
    """Every row present, every column present, entries ≥ 0, rows summing to 1 (± 1e-3)."""
    for r in table:
        if r not in rows:
            raise ValueError(f"{name}.{r}: unknown row {r!r}; rows are {', '.join(rows)}")
    for r in rows:
        if r not in table:
            raise ValueError(f"{name}.{r}: missing row")
        row = table[r]
        for c in row:
            if c not in cols:
                raise ValueError(f"{name}.{r}.{c}: unknown column {c!r}; columns are {', '.join(cols)}")
        for c in cols:
            if c not in row:
                raise ValueError(f"{name}.{r}.{c}: missing entry")
            v = row[c]
            if not np.isfinite(v) or v < 0.0:
                raise ValueError(f"{name}.{r}.{c}: must be a finite probability >= 0, got {v}")
        total = sum(row.values())
        if abs(total - 1.0) > _ROW_TOL:
            raise ValueError(f"{name}.{r}: row must sum to 1, sums to {total:.6g}")


class SemanticModel(BaseModel):
    """The validated semantic model; arrays in the order of ``categories`` / ``labels`` / ``appearance_classes``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    schema_: str = Field("semmap.semantic-model/1", alias="schema")
    vocabulary: str | None = Field(None, description="vocabulary file (simulator format) giving `categories`")
    categories: dict[str, list[str]] = Field(default_factory=dict, description="category → its label words")
    synonyms: dict[str, str] = Field(default_factory=dict, description="extra word → one of the labels")
    appearance_classes: list[str] = Field(default_factory=lambda: ["room", "hallway", "open_area"])
    category_prior: dict[str, float] | None = Field(None, description="P(C_r); uniform when absent")
    category_appearance: Table = Field(description="P(a | C): category → appearance class → probability")
    confusion: dict[str, Table] = Field(description="source → P(l | a): true class → predicted class → probability")
    label_association: float = Field(
        0.9, gt=0.0, lt=1.0, description="P(Λ ∈ labels of C | C); the rest is spread over the other labels"
    )
    synonym_cooccurrence: float = Field(
        0.5, ge=0.0, le=1.0, description="co-occurrence of a heard word with its synonyms, relative to itself (1)"
    )
    cooccurrence_floor: float = Field(0.01, gt=0.0, le=1.0, description="co-occurrence with unrelated labels")
    provenance: dict[str, Any] = Field(default_factory=dict, description="how the tables were made")
    fitted_category_prior: dict[str, float] | None = Field(
        None, description="P(C_r) fitted on the training floors' room frequencies; used as `category_prior` when "
        "`semantics.category_prior` is 'fitted' (:meth:`with_fitted_prior`)"
    )

    @model_validator(mode="after")
    def _check(self) -> SemanticModel:
        if not self.categories:
            raise ValueError("categories: empty (give `categories` or a `vocabulary` file)")
        for c, words in self.categories.items():
            if not words:
                raise ValueError(f"categories.{c}: a category needs at least one label")
        if len(set(self.appearance_classes)) != len(self.appearance_classes) or not self.appearance_classes:
            raise ValueError("appearance_classes: must be distinct and non-empty")
        cats, apps = tuple(self.categories), tuple(self.appearance_classes)
        _table_errors("category_appearance", self.category_appearance, cats, apps)
        for source, table in self.confusion.items():
            if source not in ("laser", "camera"):
                raise ValueError(f"confusion.{source}: unknown source; sources are laser, camera")
            _table_errors(f"confusion.{source}", table, apps, apps)
        for field in ("category_prior", "fitted_category_prior"):
            table = getattr(self, field)
            if table is not None:
                _table_errors(field, {"prior": table}, ("prior",), cats)
        labels = set(self.label_names)
        for word, target in self.synonyms.items():
            if target not in labels:
                raise ValueError(f"synonyms.{word}: {target!r} is not a label of any category")
        return self

    # -- arrays ---------------------------------------------------------------------------
    @property
    def category_names(self) -> tuple[str, ...]:
        return tuple(self.categories)

    @cached_property
    def label_names(self) -> tuple[str, ...]:
        """Every category's words, in file order, each once (the vocabulary's label order)."""
        out: list[str] = []
        for words in self.categories.values():
            out += [w for w in words if w not in out]
        return tuple(out)

    @cached_property
    def word_category(self) -> dict[str, str]:
        """Label word → the category whose words hold it (the later category where two do)."""
        return {w: c for c, words in self.categories.items() for w in words}

    @cached_property
    def appearance_table(self) -> FloatArray:
        """(K, A) P(a | C)."""
        return np.array([[self.category_appearance[c][a] for a in self.appearance_classes] for c in self.categories])

    def confusion_table(self, source: str) -> FloatArray:
        """(A, A) P(predicted | true) of ``source``; identity when the model has none for it."""
        apps = self.appearance_classes
        if source not in self.confusion:
            return np.eye(len(apps))
        t = self.confusion[source]
        return np.array([[t[a][b] for b in apps] for a in apps])

    @cached_property
    def prior(self) -> FloatArray:
        k = len(self.categories)
        if self.category_prior is None:
            return np.full(k, 1.0 / k)
        return np.array([self.category_prior[c] for c in self.categories])

    @cached_property
    def label_table(self) -> FloatArray:
        """(K, L) ψ(C, Λ) = P(Λ | C): ``label_association`` spread evenly over C's words, the rest over the others."""
        labels = self.label_names
        out = np.zeros((len(self.categories), len(labels)))
        for i, words in enumerate(self.categories.values()):
            own = np.array([w in words for w in labels])
            out[i, own] = self.label_association / own.sum()
            if (~own).any():
                out[i, ~own] = (1.0 - self.label_association) / (~own).sum()
            else:
                out[i] = 1.0 / len(labels)
        return out

    @cached_property
    def cooccurrence(self) -> FloatArray:
        """(L, L) P(λ = w | Λ = v, Φ = 1), rows v summing to 1: 1 for w = v, ``synonym_cooccurrence`` for words
        of a shared category (§IV-C.2: "high co-occurrence is added for words that are synonyms"), a floor else."""
        labels = self.label_names
        same = np.zeros((len(labels), len(labels)), dtype=bool)
        for words in self.categories.values():
            idx = [labels.index(w) for w in words]
            same[np.ix_(idx, idx)] = True
        m = np.where(same, self.synonym_cooccurrence, self.cooccurrence_floor)
        np.fill_diagonal(m, 1.0)
        return m / m.sum(axis=1, keepdims=True)

    def label_index(self, word: str) -> int | None:
        """Index of a heard word (case-insensitive, synonyms mapped); ``None`` when not in the vocabulary."""
        w = " ".join(word.lower().split())
        w = self.synonyms.get(w, w)
        try:
            return self.label_names.index(w)
        except ValueError:
            return None

    def new_label_category(self, word: str) -> str | None:
        """The category a word outside the vocabulary grows a new label value of (:data:`NEAREST_CATEGORY`,
        when that category is one of this model's), or ``None`` (a vocabulary word, or one we know nothing of)."""
        w = " ".join(word.lower().split())
        if self.label_index(w) is not None:
            return None
        cat = NEAREST_CATEGORY.get(w)
        return cat if cat in self.categories else None

    @cached_property
    def grown_models(self) -> dict[tuple[tuple[str, str], ...], SemanticModel]:
        """((word, category), ...) → the child of :meth:`with_labels` (memo: one child object per parent and set)."""
        return {}

    def with_labels(self, extra: Iterable[tuple[str, str]]) -> SemanticModel:
        """This model with every (word, category) of ``extra`` as one more label of that category (after its own
        words, new words in alphabetical order): the model a file listing them there would give. It depends on
        the set only and is memoised, so the same parent and set always give the same object (the parent itself
        for an empty set)."""
        key = tuple(sorted({(" ".join(w.lower().split()), c) for w, c in extra}))
        if not key:
            return self
        for w, c in key:
            if c not in self.categories:
                raise ValueError(f"unknown category {c!r}")
            if self.label_index(w) is not None:
                raise ValueError(f"{w!r} is already a label (or synonym) of the model")
        if len({w for w, _ in key}) < len(key):
            raise ValueError(f"a word can grow one label value only: {key}")
        with _GROW_LOCK:
            child = self.grown_models.get(key)
            if child is None:
                data = self.model_dump(by_alias=True)
                data["vocabulary"] = None  # the categories below are the grown model's own
                data["categories"] = {c: list(ws) + [w for w, wc in key if wc == c] for c, ws in self.categories.items()}
                data["provenance"] = {**self.provenance, "grown_labels": [list(item) for item in key]}
                child = SemanticModel.model_validate(data)
                self.grown_models[key] = child
        return child

    def with_tables(
        self, *, category_appearance: Table | None = None, confusion: dict[str, Table] | None = None,
        provenance: dict[str, Any] | None = None,
    ) -> SemanticModel:
        """A validated copy with some tables replaced (what the training commands write)."""
        data = self.model_dump(by_alias=True)
        if category_appearance is not None:
            data["category_appearance"] = category_appearance
        if confusion is not None:
            data["confusion"] = {**data["confusion"], **confusion}
        if provenance is not None:
            data["provenance"] = {**data["provenance"], **provenance}
        return SemanticModel.model_validate(data)

    def with_fitted_prior(self) -> SemanticModel:
        """A validated copy whose ``category_prior`` is ``fitted_category_prior`` (``semantics.category_prior =
        'fitted'``); an :class:`~mapping.errors.InputError` naming the field when the model has none."""
        if self.fitted_category_prior is None:
            raise InputError("<semantic model>", 0, "fitted_category_prior",
                             "absent: semantics.category_prior 'fitted' needs it (benchmarks/mapping/fit_semantic_model.py)")
        data = self.model_dump(by_alias=True)
        data["category_prior"] = dict(self.fitted_category_prior)
        return SemanticModel.model_validate(data)

    def to_json(self) -> str:
        data = self.model_dump(by_alias=True, exclude_none=True)
        if self.vocabulary is not None:
            data.pop("categories")
        return json.dumps(data, indent=1) + "\n"


def parse_semantic_model(data: Any, *, file: str = "<semantic model>", base: Path | None = None) -> SemanticModel:
    """Validate a semantic-model document; a referenced vocabulary is read relative to ``base``."""
    if not isinstance(data, dict):
        raise InputError(file, 0, "", f"expected a JSON object, got {type(data).__name__}")
    data = dict(data)
    voc = data.get("vocabulary")
    if voc is not None and "categories" not in data:
        path = (base / voc) if base is not None else Path(voc)
        try:
            vocab = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise InputError(file, 0, "vocabulary", f"cannot read {path}: {exc}") from None
        data["categories"] = vocab.get("categories", {})
        data.setdefault("appearance_classes", vocab.get("appearance_classes", ["room", "hallway", "open_area"]))
    try:
        return SemanticModel.model_validate(data)
    except ValidationError as exc:
        raise input_error_from_validation(exc, file=file, line=0) from None


def load_semantic_model(path: str | Path) -> SemanticModel:
    """Read and validate a semantic-model file (JSON, or YAML when it ends in ``.yaml``/``.yml``)."""
    p = Path(path)
    try:
        text = p.read_text()
        if p.suffix in {".yaml", ".yml"}:
            import yaml  # optional, as for config files

            try:
                data = yaml.safe_load(text)
            except yaml.YAMLError as exc:
                raise InputError(p, 0, "", f"not YAML: {exc}") from None
        else:
            data = json.loads(text)
    except OSError as exc:
        raise InputError(p, 0, "", f"cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise InputError(p, exc.lineno, "", f"not JSON: {exc.msg}") from None
    return parse_semantic_model(data, file=str(p), base=p.parent)


@lru_cache(maxsize=1)
def default_semantic_model() -> SemanticModel:
    """The shipped ``mapping/data/semantic_model.json`` (references ``default_vocabulary.json``)."""
    root = resources.files("mapping").joinpath("data")
    text = root.joinpath("semantic_model.json").read_text()
    return parse_semantic_model(json.loads(text), file="mapping/data/semantic_model.json", base=Path(str(root)))
