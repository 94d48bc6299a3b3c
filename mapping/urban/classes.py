"""Class tables of label images: the contract's default order and a route's own ``classes.json``."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from mapping.errors import InputError

# The contract's default table (spec/urban-route.md): CamVid classes as SegNet uses them.
DEFAULT_CLASSES: tuple[str, ...] = (
    "sky", "building", "pole", "road_marking", "road", "sidewalk",
    "tree", "sign_symbol", "fence", "car", "person", "bicyclist",
)  # fmt: skip
DEFAULT_UNLABELLED = 255

# Names seen in class tables (SegNet's label_colours, CamVid-32) mapped to the contract's names.
_ALIASES = {
    "pavement": "sidewalk", "side-walk": "sidewalk", "pedestrian": "person", "signsymbol": "sign_symbol",
    "sign": "sign_symbol", "roadmarking": "road_marking", "road_marking": "road_marking", "column_pole": "pole",
}  # fmt: skip


def canonical_name(name: str) -> str:
    key = name.strip().lower().replace(" ", "_")
    return _ALIASES.get(key, key)


@dataclass(frozen=True)
class ClassTable:
    """Index = position in ``names``; ``unlabelled`` pixels belong to no entity."""

    names: tuple[str, ...] = DEFAULT_CLASSES
    unlabelled: int = DEFAULT_UNLABELLED

    @property
    def n(self) -> int:
        return len(self.names)

    @property
    def entity_classes(self) -> tuple[int, ...]:
        """Label indices that form entities (every class but the unlabelled index)."""
        return tuple(i for i in range(len(self.names)) if i != self.unlabelled)

    def index(self, name: str) -> int | None:
        """Index of a class by (canonical) name, or None when the table has no such class."""
        target = canonical_name(name)
        for i, n in enumerate(self.names):
            if canonical_name(n) == target:
                return i
        return None

    def to_json(self) -> dict[str, object]:
        return {"classes": list(self.names), "unlabelled": self.unlabelled}


def load_class_table(path: Path) -> ClassTable:
    """Read ``classes.json`` (``{"classes": [...], "unlabelled": 11}``); errors name file and field."""
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(path, exc.lineno, "json", exc.msg) from None
    if not isinstance(data, dict):
        raise InputError(path, 1, "classes", "expected an object with a 'classes' list")
    names = data.get("classes")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) and n for n in names):
        raise InputError(path, 1, "classes", "expected a non-empty list of class names")
    unl = data.get("unlabelled", DEFAULT_UNLABELLED)
    if not isinstance(unl, int) or isinstance(unl, bool) or not 0 <= unl <= 65535:
        raise InputError(path, 1, "unlabelled", f"expected an integer label index, got {unl!r}")
    canon = [canonical_name(n) for n in names]
    if len(set(canon)) != len(canon):
        raise InputError(path, 1, "classes", "class names repeat")
    return ClassTable(names=tuple(names), unlabelled=unl)
