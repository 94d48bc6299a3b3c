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
"""

from __future__ import annotations

import math

from mapping.config import SemmapConfig
from mapping.filter.doorways import Passages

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
