"""The door-stay cut's option rules (``regions.door_stay_*``; beyond the paper): which nodes the cut at a node past a
doorway may move, or none.

:func:`mapping.filter.regions.door_stay_cut` draws one cut per node past a doorway, moving the current region's older
nodes (all but the newest). Each option either vetoes that cut or re-selects the nodes it moves.
:class:`DoorStayPolicy`, built once per region configuration (:func:`door_stay_policy`), holds the rules the options
turn on and applies them in this order:

Before the draw (a rule that says no: no cut and no draw):

1. ``door_stay_peek`` (with ``door_stay_rejoin``): straight back out of a node peeked into, which the cut there left
   alone, the newest node joined the place it came from (:func:`mapping.filter.door_stay.rejoin_after_peek` makes
   that move).
2. ``door_stay_rejoin``: a door two stretches deep was drawn at the node in it, which rejoined this region: the
   newest node is on the same side of the door as the region's older nodes, not past the door from them.
3. ``door_stay_exit_room`` (re-selects): back out of a room the draw on the way in left in this region, the cut moves
   the room's nodes only, and reads r off them (:func:`mapping.filter.room_exit.room_left_uncut`).
4. ``min_nodes``: fewer nodes to move than ``regions.min_nodes``.

At the draw (a rule that says no: no cut, but the draw is made all the same, so the random stream of the later draws,
shared by the particles, is the one without the option):

5. r (:func:`mapping.filter.unseen_door.door_stay_ratio`): nothing behind the door to read r from
   (``door_stay_unseen`` = "spectral").
6. ``door_stay_wall``: the doorway is no gap in a wall (:func:`mapping.filter.door_walls.in_wall`: a gap between
   furniture inside a room).
7. ``door_stay_closure``: closing the doorway leaves a way round it (:func:`mapping.filter.door_closure.closes_off`).
8. ``door_stay_peek``: straight back out of a node peeked into that rule 1 found nothing to rejoin for: the newest
   node is on the side of the door the region's older nodes are.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mapping.config import RegionConfig, SemmapConfig
from mapping.filter.door_closure import closes_off
from mapping.filter.door_stay import back_from_peek, rejoin_after_peek
from mapping.filter.door_walls import in_wall
from mapping.filter.room_exit import room_left_uncut
from mapping.filter.unseen_door import door_stay_ratio
from mapping.trace import Trace

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.filter.shared_evidence import SharedEvidence


@dataclass(frozen=True)
class DoorStayCase:
    """A door-stay cut under consideration: particle ``p``'s current ``region``, its member ``nodes`` and its
    ``newest`` node (past a doorway); ``peeked``: the newest node is straight back out of a node peeked into
    (``door_stay_peek``, :func:`mapping.filter.door_stay.back_from_peek`)."""

    p: Particle
    region: int
    nodes: tuple[int, ...]
    newest: int
    config: SemmapConfig
    evidence: SharedEvidence
    trace: Trace
    peeked: bool


@dataclass(frozen=True)
class DoorStayCut:
    """The policy's answer when a draw is made: the nodes the cut moves and its ``r`` (None: vetoed at the draw)."""

    moved: list[int]
    ratio: float | None


#: A rule before the draw: True = no cut, no draw.
Skip = Callable[[DoorStayCase], bool]
#: A rule that re-selects the nodes the cut moves.
Reselect = Callable[[DoorStayCase, list[int]], list[int]]
#: A rule at the draw: True = no cut (the draw is made all the same).
Veto = Callable[[DoorStayCase], bool]


def rejoined_after_peek(c: DoorStayCase) -> bool:
    """Rule 1: back out of a node peeked into, the newest node joined the place it came from."""
    if not c.peeked:
        return False
    return rejoin_after_peek(c.p, c.region, config=c.config, evidence=c.evidence, trace=c.trace) is not None


def door_two_deep(c: DoorStayCase) -> bool:
    """Rule 2: the node before the newest is past a door too, and the node before it is in another region."""
    n = c.newest
    return (n >= 2 and c.p.topology.region_of[n - 2] != c.region
            and c.evidence.similarity.passages.past_door(n - 1, door_width=c.config.doorways.width))  # fmt: skip


def room_nodes(c: DoorStayCase, moved: list[int]) -> list[int]:
    """Rule 3: the nodes of the room the newest node ends an excursion of, else ``moved``."""
    return room_left_uncut(c.p, c.nodes, c.newest, config=c.config, evidence=c.evidence) or moved


def not_in_wall(c: DoorStayCase) -> bool:
    """Rule 6: the doorway is no gap in a wall."""
    return not in_wall(c.p, c.newest, config=c.config, evidence=c.evidence)


def way_round(c: DoorStayCase) -> bool:
    """Rule 7: closing the doorway leaves a way round it."""
    return not closes_off(c.p, c.newest, config=c.config, evidence=c.evidence)


def back_out_of_peek(c: DoorStayCase) -> bool:
    """Rule 8: straight back out of a node peeked into."""
    return c.peeked


@dataclass(frozen=True)
class DoorStayPolicy:
    """The rules the region options turn on, in the order of the module's docstring."""

    peek: bool
    skips: tuple[Skip, ...]
    reselects: tuple[Reselect, ...]
    min_nodes: int
    vetoes: tuple[Veto, ...]

    @classmethod
    def of(cls, cfg: RegionConfig) -> DoorStayPolicy:
        peek = cfg.door_stay_peek and cfg.door_stay_rejoin is not None
        rejoin = cfg.door_stay_rejoin is not None
        return cls(
            peek=peek,
            skips=(*((rejoined_after_peek,) if peek else ()), *((door_two_deep,) if rejoin else ())),
            reselects=(room_nodes,) if cfg.door_stay_exit_room else (),
            min_nodes=cfg.min_nodes,
            vetoes=(*((not_in_wall,) if cfg.door_stay_wall is not None else ()),
                    *((way_round,) if cfg.door_stay_closure is not None else ()),
                    *((back_out_of_peek,) if peek else ())),
        )  # fmt: skip

    def cut(
        self, p: Particle, region: int, nodes: tuple[int, ...], newest: int, *, config: SemmapConfig,
        evidence: SharedEvidence, trace: Trace,
    ) -> DoorStayCut | None:
        """The door-stay cut at ``newest`` (past a doorway) in ``region`` of ``nodes``: None when no draw is made
        (rules 1-4), else the nodes it moves and its r, None when a rule vetoes it at the draw (rules 5-8)."""
        peeked = self.peek and back_from_peek(p, newest, config=config, evidence=evidence)
        c = DoorStayCase(p, region, nodes, newest, config, evidence, trace, peeked)
        if any(skip(c) for skip in self.skips):
            return None
        moved = [n for n in nodes if n != newest]
        for reselect in self.reselects:
            moved = reselect(c, moved)
        if len(moved) < self.min_nodes:
            return None
        ratio = door_stay_ratio(p, newest, moved, config=config, evidence=evidence)
        if ratio is None or any(veto(c) for veto in self.vetoes):
            return DoorStayCut(moved, None)
        return DoorStayCut(moved, ratio)


@functools.lru_cache(maxsize=16)
def door_stay_policy(cfg: RegionConfig) -> DoorStayPolicy:
    """The policy of the region options ``cfg``, built once per configuration."""
    return DoorStayPolicy.of(cfg)
