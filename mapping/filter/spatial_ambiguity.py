"""The ambiguity test on the spatial prior's long closures (``closures.spatial_ambiguity_nodes``, off; issue 18).

Under ``place_recognition.submap_fitness`` only appearance proposals pass the submap tests
(:mod:`mapping.filter.place_verification`); a proposal of the spatial prior that converges is accepted outright. In a
corridor the region match converges as readily with the current submap slid along the corridor's axis as at the
right pose; when one particle accepts such a slide, the revisit term ``weights.revisit_closures`` scores it far above
the others and the filter resamples onto it (a simulated corridor tour; benchmarks/results/notes/issue18-loops.md,
revamb). With
this option a converged spatial match between nodes at least ``closures.spatial_ambiguity_nodes`` apart must pass the
submaps' ambiguity test (:mod:`mapping.filter.closure_submaps`, Lowe's ratio of the two best correlative peaks):
when the best score beyond ``closures.ambiguity_radius`` of the match reaches ``closures.ambiguity_ratio`` of the best
within it, the match is refused before it becomes a constraint, so neither the pose graph, the topology nor the
revisit term sees it. Only the ambiguity test: the score, chain and free-space tests refuse right returns on real
logs (FR clinic, Intel; issue-18 notes). Shorter matches (a region's neighbours along the same pass) are left alone:
along a corridor every one of them is ambiguous, and the odometry already fixes them.

Deviation from the ICRA 2014 paper (docs/semantic-graph.md, "Closure verification against submaps"): the paper
accepts any converged match.
"""

from __future__ import annotations

from collections.abc import Sequence

from mapping.filter.closure_submaps import SubmapVerifier
from mapping.filter.place_verification import Converged, is_appearance
from mapping.trace import ProposalSource


def ambiguous_spatial(verifier: SubmapVerifier, converged: Sequence[Converged], sources: dict[int, ProposalSource],
                      windows: dict[int, tuple[float, float]], *, min_nodes: int,
                      ratio: float) -> dict[int, tuple[float, float]]:
    """The ``converged`` matches (by index) of spatial-prior proposals spanning at least ``min_nodes`` nodes whose
    second correlative peak reaches ``ratio`` of the first, with their (peak, second); ``sources`` and ``windows``
    are the round's, by candidate region."""
    out: dict[int, tuple[float, float]] = {}
    for k, (region, ref_node, cur_node, pose) in enumerate(converged):
        if is_appearance(sources.get(region)) or abs(cur_node - ref_node) < min_nodes:
            continue
        peak, second = verifier.ambiguity(ref_node, cur_node, pose, windows[region][0])
        if peak <= 0.0 or second >= ratio * peak:
            out[k] = (peak, second)
    return out
