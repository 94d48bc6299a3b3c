"""A laser model's own confusion table P(l | a), shipped beside the model (docs/models/laser-classifier.md).

The factor graph turns a laser classifier's output q into evidence e(a) = Σ_l P(l | a) q(l) (Fig. 4's a_n — l_n
factor). How much to trust q is a property of the classifier, measured on scans of buildings it never saw: each
shipped model of a field of view other than 180° has its table in ``mapping/data/laser_confusion_fov<N>.json``,
written by ``semmap train-laser --fov N --confusion-out`` (the held-out maps of
:data:`~mapping.semantics.laser_data.TABLE_MAPS`). The 180° model's table is the semantic model's
``confusion.laser`` (written by ``--update-model``), measured on every held-out map, the varied test bed's six
scored buildings among them; the same model's table on :data:`~mapping.semantics.laser_data.TABLE_MAPS` only is
``mapping/data/laser_confusion_fov180.json``, which ``semantics.laser_confusion_held_out`` puts in its place
(:func:`with_held_out_laser_confusion`). The rule which model gets which table is
:data:`mapping.semantics.builtin.LASER_MODELS`.
"""

from __future__ import annotations

import json
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from mapping.errors import InputError
from mapping.events import input_error_from_validation
from mapping.semantics.model import SemanticModel, Table, _table_errors

SCHEMA = "semmap.laser-confusion/1"


class LaserConfusion(BaseModel):
    """P(predicted | true) of one laser model on held-out scans, with the scans it was measured on."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    schema_: str = Field(SCHEMA, alias="schema")
    classes: list[str] = Field(description="appearance classes: the table's rows and columns")
    confusion: Table = Field(description="true class → predicted class → probability (rows sum to 1)")
    test_maps: list[str] = Field(description="held-out maps whose scans measured the table")
    test_scans: int = Field(ge=1)
    confusion_counts: list[list[int]] = Field(description="scan counts, rows true, columns predicted (classes order)")
    command: str = Field(description="the training command that wrote the table")

    @model_validator(mode="after")
    def _check(self) -> LaserConfusion:
        if self.schema_ != SCHEMA:
            raise ValueError(f"schema: expected {SCHEMA!r}, got {self.schema_!r}")
        _table_errors("confusion", self.confusion, tuple(self.classes), tuple(self.classes))
        return self


def load_laser_confusion(text: str, where: str | Path) -> LaserConfusion:
    """Parse a confusion file's text; errors name the file and the field."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(where, exc.lineno, "", f"not JSON: {exc.msg}") from None
    try:
        return LaserConfusion.model_validate(data)
    except ValidationError as exc:
        raise input_error_from_validation(exc, file=str(where), line=0) from None


def confusion_from_counts(counts: list[list[int]], classes: list[str]) -> Table:
    """Row-normalised counts rounded to 4 decimals, each row's rounding put on its largest entry (sums to 1); a
    class without scans gets the identity row (no confusion measured)."""
    out: Table = {}
    for c, row in zip(classes, counts):
        total = sum(row)
        if total == 0:
            out[c] = {k: float(k == c) for k in classes}
            continue
        r = [round(v / total, 4) for v in row]
        k = max(range(len(r)), key=r.__getitem__)
        r[k] = round(r[k] + 1.0 - sum(r), 4)
        out[c] = dict(zip(classes, r))
    return out


#: The 180° model's table measured on the held-out maps no varied-test-bed tour scores (package path).
HELD_OUT_180 = "data/laser_confusion_fov180.json"


def with_held_out_laser_confusion(model: SemanticModel) -> SemanticModel:
    """``model`` with ``confusion.laser`` replaced by :data:`HELD_OUT_180`'s table (its classes must be the model's
    appearance classes; an :class:`~mapping.errors.InputError` naming the file otherwise)."""
    from importlib import resources

    where = f"mapping/{HELD_OUT_180}"
    table = load_laser_confusion(resources.files("mapping").joinpath(HELD_OUT_180).read_text(), where)
    if table.classes != list(model.appearance_classes):
        raise InputError(where, 0, "classes", f"{table.classes} are not the semantic model's appearance classes "
                         f"{list(model.appearance_classes)}")
    return model.with_tables(confusion={"laser": table.confusion},
                             provenance={"confusion.laser": f"{table.command} (on {', '.join(table.test_maps)})"})
