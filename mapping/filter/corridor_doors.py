"""Doorways as wide as a door in a wide corridor (``doorways.corridor_ratio``; beyond the paper).

Region allocation (step 1a) reads a passage the robot drove through as a doorway when it is narrower than
``doorways.width`` (:mod:`mapping.filter.doorways`): the door-stay cut is drawn past one, the excursion of the
exit-room cut is entered and left through one. One width in metres for every building is a guess at the widest
door: a plan whose doors are as wide as that threshold (or drawn at a scale that makes them so) has some doors
read as doorways and others, a few centimetres wider, not. A door is narrower than the corridor it opens from,
whatever the building's scale, so with the option a passage is also a doorway when it is narrower than
``corridor_ratio`` times the corridor the tour runs along: the median of every finite passage of the path so far
(a tour spends most of its path in the corridors and halls it goes along; the median is read once there are
``corridor_stretches`` of them, so the first metres of the tour, in whatever room the tour starts in, do not set
it). The width never exceeds :data:`DOUBLE_DOOR_M` (two door leaves of the largest width a building code allows)
nor falls below ``doorways.width``, so where the corridor is narrow every passage is read as without the option.
The width is the same for every particle (the path's passages are shared evidence); everything of step 1a that
reads ``doorways.width`` reads it (the door-stay cut and its exit-room and peek rules, the excursion cut, the
doorway evidence of eq. 6's alpha); the merges (step 1c) and the end-of-tour steps keep ``doorways.width``.

With ``doorways.hall_ratio`` (the hall a door opens from), the corridor is read off the particle's regions instead
of the whole path: the current region (going into a room from the hall) and the region it was entered from (coming
out of a room cut off on the way in), the wider of the halls their paths run along (:meth:`Passages.hall_width`, the test
the end-of-tour hall merge reads: a median passage as wide as a hall, the path as wide all along), None in a room, in
open space and for too short a path, where every passage is read as without the option. A door in any position
reduces the width of the corridor it opens into by no more than one-half (IBC 2018 §1005.7.1), so a door leaf off a
corridor is at most half the corridor's width, whatever the plan's scale: the ratio is 0.5. The region is the
particle's own, so the width is per particle; a wide hall's narrowings under half its width (furniture, a pillar
beside a wall) read as doorways too, up to :data:`DOUBLE_DOOR_M`.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence

from typing import TYPE_CHECKING

from mapping.config import SemmapConfig
from mapping.filter.doorways import Passages

if TYPE_CHECKING:
    from mapping.filter.particle import Particle

#: Metres: the widest pair of door leaves, two leaves of 48 in (1219 mm), the largest swinging door leaf of the
#: International Building Code (IBC 2018 §1010.1.1); single leaves are at least 32 in (813 mm) clear.
DOUBLE_DOOR_M = 2.44


def corridor_width(passages: Passages, *, min_stretches: int) -> float | None:
    """The median of the finite passages of the path's stretches so far, or None with fewer than
    ``min_stretches`` of them."""
    widths = sorted(w for n in range(len(passages.own) - 1) if math.isfinite(w := passages.passage(n)))
    if len(widths) < min_stretches:
        return None
    mid = len(widths) // 2
    return widths[mid] if len(widths) % 2 else 0.5 * (widths[mid - 1] + widths[mid])


def corridor_doors(config: SemmapConfig, passages: Passages) -> SemmapConfig:
    """``config`` with ``doorways.width`` raised to ``corridor_ratio`` times the :func:`corridor_width` (at most
    :data:`DOUBLE_DOOR_M`), when ``doorways.corridor_ratio`` is set and that is wider; else ``config`` itself."""
    doors = config.doorways
    if doors.corridor_ratio is None:
        return config
    corridor = corridor_width(passages, min_stretches=doors.corridor_stretches)
    if corridor is None:
        return config
    width = min(doors.corridor_ratio * corridor, DOUBLE_DOOR_M)
    if width <= doors.width:
        return config
    return config.model_copy(update={"doorways": doors.model_copy(update={"width": width})})


def entered_from(p: Particle, region: int) -> list[list[int]]:
    """The members of particle ``p``'s ``region`` and of the region holding the node before its first (the region
    it was entered from), when there is one."""
    members = p.topology.members[region]
    first = min(members)
    if first == 0:
        return [members]
    return [members, p.topology.members[p.topology.region_of[first - 1]]]


def hall_doors(config: SemmapConfig, passages: Passages, regions: Sequence[Collection[int]]) -> SemmapConfig:
    """``config`` with ``doorways.width`` raised to ``hall_ratio`` times the width of the widest hall one of
    ``regions`` runs along (:meth:`Passages.hall_width` with ``regions.uniform_ratio``, ``merge.uniform_hall_share``
    and ``merge.uniform_hall_stretches``; at most :data:`DOUBLE_DOOR_M`), when ``doorways.hall_ratio`` is set, one
    runs along a hall and that is wider; else ``config`` itself."""
    doors = config.doorways
    if doors.hall_ratio is None:
        return config
    halls = [w for members in regions if (w := passages.hall_width(
        members, door_width=doors.width, ratio=config.regions.uniform_ratio, share=config.merge.uniform_hall_share,
        min_stretches=config.merge.uniform_hall_stretches)) is not None]  # fmt: skip
    if not halls:
        return config
    width = min(doors.hall_ratio * max(halls), DOUBLE_DOOR_M)
    if width <= doors.width:
        return config
    return config.model_copy(update={"doorways": doors.model_copy(update={"width": width})})
