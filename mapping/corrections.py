"""Corrections as evidence (issue 20 item 4): a person who knows the building renames a region, says two regions are
one room, that a region is two rooms, or that two regions are not the same place; and undoes any of them.

The paper has none of this; the model here is the simplest one that acts on every particle (docs/uncertainty.md,
Corrections):

* A correction names regions of the map the person saw (the ML particle's); the server turns them into **node sets**
  (anchors) when it stores the event (:class:`~mapping.events.CorrectionEvent`), so it means the same in every
  particle, whatever their region ids, and on replay.
* ``rename``: a label factor with P(Φ = 1) = :data:`CORRECTION_CORRESPONDENCE` (a near-certain observation, where an
  utterance has 0.8) on the anchor node each particle's majority region of the anchors holds (the lowest such node);
  like an utterance's factor it follows its node through later splits and merges.
* ``not_label`` ("this is not the kitchen"): the negated label factor
  (:meth:`~mapping.semantics.factor_graph.FactorGraphSemantics.observe_not_label`) on that node, with the same
  P(Φ = 1).
* ``merge``, ``split``, ``not_same``: **constraints** on which anchors share a region. Every particle that breaks one
  is repaired (its regions merged or split, the semantic layer following), when the correction is made and again after
  every later node (the filter's own bisections and merges cannot undo it). ``merge``: every region holding an anchor
  of either set becomes one. ``split`` at node k: a region holding anchors of both sets loses its nodes from k on to a
  new region. ``not_same``: a region holding anchors of both sets is split by nearest anchor (each node goes to the
  side of the anchor closest to it in the particle's pose estimate), so the filter's later merges between them are
  undone as soon as they happen. Repairs change no weight and no pose: the constraint is certain, so no particle is
  wrong about it after the repair (a particle's weight is its laser likelihood, which a topology edit leaves alone).
* **Undo** restores the map exactly: the map becomes the one of the same log without that correction. A running mapper
  cannot subtract a topology edit that later steps built on, so :meth:`Corrections.push` raises
  :class:`ReplayNeeded` for the undo of a correction it applied; the caller rebuilds the mapper from its log with
  the correction in ``withdrawn`` (a mapper skips those; their undo is then a no-op). :func:`withdrawn_corrections`
  finds them in a whole log, so a replay from the log gives that map at once.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from mapping.events import AnyEvent, CorrectionEvent, CorrectionLog, CorrectionWithdrawEvent, withdraw_state
from mapping.language.labels import resolve_label

__all__ = ["CORRECTION_CORRESPONDENCE", "CorrectionLog", "Corrections", "ReplayNeeded", "correction_fields", "correction_key",
           "withdrawn_corrections"]

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.uncertainty import ParticleBelief

#: P(Φ = 1) of a rename's (and a not_label's) label factor: a person correcting the map is (nearly) certain;
#: an utterance has 0.8.
CORRECTION_CORRESPONDENCE = 0.99


class ReplayNeeded(Exception):
    """The undo of correction ``index``, which this mapper applied: rebuild it from its log with ``index`` withdrawn."""

    def __init__(self, index: int) -> None:
        self.index = index
        super().__init__(f"correction {index} was applied: replay the log without it")


def correction_key(index: int) -> str:
    """The semantic layer's key of a rename's label factor."""
    return f"correction:{index}"


def withdrawn_corrections(events: Iterable[AnyEvent]) -> frozenset[int]:
    """Indices of the corrections a log withdraws anywhere (a mapper built with them skips them)."""
    return frozenset(e.correction for e in events if isinstance(e, CorrectionWithdrawEvent))


def _holding(p: Particle, nodes: Sequence[int]) -> dict[int, list[int]]:
    """Region → the anchor nodes it holds, in node order."""
    out: dict[int, list[int]] = {}
    for n in sorted(nodes):
        out.setdefault(p.topology.region_of[n], []).append(n)
    return out


def _majority_node(p: Particle, nodes: Sequence[int]) -> int:
    """The lowest anchor node of the region holding most anchors (ties: the region of the lowest node)."""
    held = _holding(p, nodes)
    best = max(held.values(), key=lambda ns: (len(ns), -ns[0]))
    return best[0]


def _merge(p: Particle, regions: Sequence[int]) -> bool:
    keep, *rest = sorted(set(regions))
    for r in rest:
        p.topology.merge(keep, r)
        p.semantics.merge(keep, r)
    return bool(rest)


def _split(p: Particle, region: int, moved: list[int]) -> None:
    new = p.topology.split(region, moved)
    p.semantics.split(region, new, moved)


def _apart(p: Particle, first: Sequence[int], second: Sequence[int], at_node: int | None) -> bool:
    """Split every region holding anchors of both sets; returns whether any was."""
    changed = False
    while True:
        a, b = _holding(p, first), _holding(p, second)
        shared = sorted(set(a) & set(b))
        if not shared:
            return changed
        r = shared[0]
        members = p.topology.members[r]
        if at_node is not None:
            moved = [n for n in members if n >= at_node]
        else:  # nearest anchor in this particle's pose estimate: the B side moves out
            xy = p.est[:, :2]
            da = np.min(np.linalg.norm(xy[members][:, None] - xy[a[r]][None], axis=2), axis=1)
            db = np.min(np.linalg.norm(xy[members][:, None] - xy[b[r]][None], axis=2), axis=1)
            side_b = set(b[r])
            moved = [n for n, x, y in zip(members, da, db) if n in side_b or (y < x and n not in a[r])]
        _split(p, r, moved)
        changed = True


class Corrections:
    """A mapper's corrections: the live ones act on every particle, the ``withdrawn`` ones are skipped."""

    def __init__(self, withdrawn: Iterable[int] = ()) -> None:
        self.withdrawn = frozenset(withdrawn)
        self.events: list[CorrectionEvent] = []  # every correction of the stream, in order
        self.undone: set[int] = set()  # withdrawn and seen withdrawn

    @property
    def live(self) -> list[tuple[int, CorrectionEvent]]:
        return [(i, e) for i, e in enumerate(self.events) if i not in self.withdrawn and i not in self.undone]

    def push(self, particles: list[Particle], event: CorrectionEvent | CorrectionWithdrawEvent, n_nodes: int) -> None:
        """Apply a correction to every particle, or take one back. ValueError for an anchor beyond the ``n_nodes``
        mapped or an undo of a correction not made or undone already (readers check these first, naming the field);
        :class:`ReplayNeeded` for the undo of a correction this mapper applied."""
        if isinstance(event, CorrectionWithdrawEvent):
            k = event.correction
            state = withdraw_state(k, heard=len(self.events), withdrawn=self.undone)
            if state != "live":
                why = "was undone already" if state == "withdrawn" else f"is not one of the {len(self.events)} made"
                raise ValueError(f"withdraw_correction: correction {k} {why}")
            if k not in self.withdrawn:
                raise ReplayNeeded(k)
            self.undone.add(k)
            return
        bad = [n for s in event.nodes for n in s if n >= n_nodes] + ([event.at_node] if event.at_node is not None
                                                                       and event.at_node >= n_nodes else [])
        if bad:
            raise ValueError(f"correction: node {bad[0]} is not mapped ({n_nodes} nodes)")
        index = len(self.events)
        self.events.append(event)
        if index in self.withdrawn:
            return
        if event.kind in ("rename", "not_label"):
            assert event.label is not None
            for p in particles:
                observe = p.semantics.observe_label if event.kind == "rename" else p.semantics.observe_not_label
                observe(_majority_node(p, event.nodes[0]), event.label, CORRECTION_CORRESPONDENCE,
                        key=correction_key(index))
        self.enforce(particles)

    def enforce(self, particles: list[Particle]) -> int:
        """Repair every particle that breaks a live constraint (merge, split, not_same); returns how many repairs."""
        repairs = 0
        constraints = [e for _, e in self.live if e.kind in ("merge", "split", "not_same")]
        for p in particles if constraints else ():
            for e in constraints:
                first, second = e.nodes
                if e.kind == "merge":
                    repairs += _merge(p, [*_holding(p, first), *_holding(p, second)])
                else:
                    repairs += _apart(p, first, second, e.at_node)
        return repairs


def correction_fields(
    belief: ParticleBelief, kind: str, named: list[int], *, label: str | None = None, at_node: int | None = None
) -> dict[str, Any]:
    """The stored :class:`CorrectionEvent`'s fields for a correction of ``kind`` naming the ML particle's regions
    ``named``: the regions as node sets (the same meaning in every particle and on replay), the label resolved;
    ``{"error": "field: reason"}`` when it cannot be made."""
    topo = belief.ml.topology
    field = "region" if kind in ("rename", "not_label", "split") else "regions"
    for i, r in enumerate(named):
        if r not in topo.members:
            where = field if field == "region" else f"regions[{i}]"
            return {"error": f"{where}: no region {r} in the map (regions {', '.join(map(str, topo.regions()))})"}
    out: dict[str, Any] = {"kind": kind, "regions": named}
    if kind in ("rename", "not_label"):
        resolved = resolve_label(belief.ml.semantics, label or "")
        if resolved is None or (kind == "not_label" and resolved.via in ("new", "nearest_category")):
            return {"error": f"label: {label!r} is not a place word this map knows"}
        out |= {"nodes": [list(topo.members[named[0]])], "label": resolved.label}
    elif kind == "split":
        members = topo.members[named[0]]
        k = at_node
        if k not in members:
            return {"error": f"at_node: node {k} is not in region {named[0]} (its nodes {members[0]}..{members[-1]})"}
        before = [n for n in members if n < k]  # type: ignore[operator]
        if not before:
            return {"error": f"at_node: node {k} is region {named[0]}'s first node: nothing would be left before it"}
        out |= {"nodes": [before, [n for n in members if n >= k]], "at_node": k}  # type: ignore[operator]
    else:
        out |= {"nodes": [list(topo.members[r]) for r in named]}
    return out
