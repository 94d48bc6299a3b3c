"""What the chat says back: the change an utterance (or taking one back) made, in words, and why an utterance
was not understood, with an example of one that is. Pure functions of the snapshots and the parse."""

from __future__ import annotations

from server.models import RegionChange
from server.narration_view import RegionSnapshot

#: how many regions a reply names (the ones whose label or category moved most)
REPLY_REGIONS = 2
#: a change smaller than this (in probability) is not worth a sentence
MIN_REPORTED_CHANGE = 0.005

_EXAMPLES = "“this is the kitchen” (where you stand) or “the office is next to the elevator lobby”"
_REJECTIONS = {
    "question": "That is a question; I learn from descriptions. Say for example " + _EXAMPLES + ".",
    "command": "That sounds like a command (where to go); I learn what is where. Say for example " + _EXAMPLES + ".",
    "negation": "I do not use negated descriptions (“this is not …”); say what the place is, for example "
                "“this is the corridor”.",
    "no_spatial_content": "I found neither a place name nor a spatial relation in that. Try " + _EXAMPLES + ".",
    "unknown_relation": "I do not know that relation ({detail}). Try for example “the lab is at the end of the "
                        "hallway”.",
    "unparsed": "I could not read that as a description ({detail}). Try " + _EXAMPLES + ".",
}  # fmt: skip


def pretty(name: str) -> str:
    """``elevator_lobby`` → ``elevator lobby`` (vocabulary names are snake_case)."""
    return name.replace("_", " ")


def rejection_message(reason: str | None, text: str, *, language: bool = True) -> str:
    """A sentence for a not-understood utterance, with an example of what is understood."""
    if not language:
        return "Language is off for this session: the utterance is stored but does not change the map."
    code = reason.removeprefix("text: ") if reason else "unparsed"
    template = _REJECTIONS.get(code)
    if template is None:  # the parser's own reason (e.g. no parser available) is already a sentence
        return reason or "Not understood."
    detail = ""
    if "{detail}" in template:
        try:
            from mapping.language import parse_utterance

            detail = parse_utterance(text).detail
        except (ImportError, ValueError, LookupError):
            detail = code
    return template.format(detail=detail or code)


def moved_regions(before: RegionSnapshot, after: RegionSnapshot, *, tol: float = 1e-9) -> list[int]:
    """Regions whose label distribution moved (or that are new): the answers' ``regions_changed``."""
    out = []
    for r, d in after.items():
        old = before.get(r)
        if old is None or old["labels"].keys() != d["labels"].keys() or any(
            abs(old["labels"][k] - v) > tol for k, v in d["labels"].items()
        ):
            out.append(r)
    return sorted(out)


def _largest(old: dict[str, float], new: dict[str, float]) -> tuple[str, float, float]:
    """The name whose probability moved most between ``old`` and ``new`` (ties: the likelier after)."""
    names = set(old) | set(new)
    name = max(sorted(names), key=lambda n: (abs(new.get(n, 0.0) - old.get(n, 0.0)), new.get(n, 0.0)))
    return name, old.get(name, 0.0), new.get(name, 0.0)


def region_changes(before: RegionSnapshot, after: RegionSnapshot, *, top: int = REPLY_REGIONS) -> list[RegionChange]:
    """The ``top`` regions whose label or category probability moved most, each with its largest move.

    A region new since ``before`` counts from a uniform distribution (what an unobserved region holds)."""
    found: list[RegionChange] = []
    for r, d in after.items():
        old = before.get(r)
        best: RegionChange | None = None
        for kind, key in (("label", "labels"), ("category", "category")):
            new = d[key]
            prior = old[key] if old is not None else {n: 1.0 / len(new) for n in new} if new else {}
            name, p0, p1 = _largest(prior, new)
            if best is None or abs(p1 - p0) > abs(best.after - best.before):
                best = RegionChange(region=r, kind=kind, name=name, before=p0, after=p1, new=old is None)  # type: ignore[arg-type]
        if best is not None and abs(best.after - best.before) >= MIN_REPORTED_CHANGE:
            found.append(best)
    found.sort(key=lambda c: (-abs(c.after - c.before), c.region))
    return found[:top]


def _pct(p: float) -> str:
    return f"{p * 100:.0f}%" if p >= 0.01 or p == 0 else f"{p * 100:.1f}%"


def change_sentence(changes: list[RegionChange]) -> str:
    """``Region 3: label “kitchen” 12% → 81%; region 5: category “lounge” 30% → 22%.`` (or that nothing moved)."""
    if not changes:
        return "No region's label or category moved noticeably."
    parts = []
    for c in changes:
        verb = "new region" if c.new else "region"
        parts.append(f"{verb} {c.region}: {c.kind} “{pretty(c.name)}” {_pct(c.before)} → {_pct(c.after)}")
    text = "; ".join(parts)
    return text[0].upper() + text[1:] + "."
