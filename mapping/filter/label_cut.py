"""A spectral cut between places heard as different kinds of place (``regions.label_cut_alpha``; beyond the paper).

ICRA 2014 §IV-A.1 draws the region allocation from the normalised cut alone (eq. 6), and the semantic layer then
gives every region one category (§IV-C): language never moves a region boundary. On the varied test bed's open-plan
buildings the normalised cut keeps several rooms in one region (an office beside the corridor it opens on, a lounge
and a lobby across a wide gap), and with dense narration that is where most of the accuracy is lost
(``benchmarks.language.dense_cause_audit``, cause (a)): the guide has said "this is the office" on one side of a cut
that eq. 6 rejected, while the other side is a corridor or was named as another place. Such a cut is drawn with
``regions.label_cut_alpha`` (used when below eq. 6's α), so the same draw accepts it more readily; the draw itself is
unchanged (one uniform per proposal), so the random stream of every later draw is the one without the option.

A side's kind of place is the category of the heard labels on its nodes when one category's Σ ρ reaches
``regions.label_cut_mass`` (the most heard), else the category its nodes' classifier outputs favour as one place
(:meth:`FactorGraphSemantics.appearance_category`). The cut counts as between two kinds of place when at least one
side is heard and the two categories differ; without any heard label nothing changes. With ``regions.label_cut_looks``
a cut between a heard side and a side read by its looks also needs the two sides' looks to differ (the heard side's
own appearance category against the other's): where one room's scans are all misread alike (the varied bed's office_g,
whose offices scan as open area), the heard "office" and the unheard side's lab-like looks are one place.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mapping.config import RegionConfig
    from mapping.filter.particle import Particle


def side_category(p: Particle, nodes: list[int], *, mass: float) -> tuple[str | None, bool]:
    """(the side's kind of place, whether it was heard) for ``nodes`` of particle ``p`` (module docstring)."""
    sem = p.semantics
    heard = sem.heard_category_mass
    if heard is None:
        return None, False
    labels = heard(nodes)
    if labels:
        top = max(sorted(labels), key=lambda c: labels[c])
        if labels[top] >= mass:
            return top, True
    return sem.appearance_category(nodes), False


def label_cut_alpha(p: Particle, nodes: tuple[int, ...], moved: list[int], alpha: float, config: RegionConfig) -> float:
    """eq. 6's α for the cut of ``nodes`` moving ``moved``: ``min(alpha, label_cut_alpha)`` when the two sides are
    heard as different kinds of place (module docstring), else ``alpha``."""
    cut = config.label_cut_alpha
    if cut is None or cut >= alpha or not moved or len(moved) == len(nodes):
        return alpha
    out = set(moved)
    side_a, side_b = list(moved), [n for n in nodes if n not in out]
    a, heard_a = side_category(p, side_a, mass=config.label_cut_mass)
    b, heard_b = side_category(p, side_b, mass=config.label_cut_mass)
    if not (heard_a or heard_b) or a is None or b is None or a == b:
        return alpha
    if config.label_cut_looks and heard_a != heard_b:
        # One side heard, the other read by its looks: the heard side must also look unlike the other (a room
        # whose scans are misread alike, office_g's offices read as open area, is not two places).
        sem = p.semantics
        if sem.appearance_category(side_a) == sem.appearance_category(side_b):
            return alpha
    return cut
