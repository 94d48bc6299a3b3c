"""The spatial proposal an appearance proposal displaced, matched again when the appearance match fails
(``place_recognition.spatial_fallback``; issue 18).

With place recognition on, a region that some node of R_i looks like is proposed from its appearance match: the
match starts from the particle's estimate with R_i moved onto the match, in the fixed window, between the two
nodes the descriptor paired (:meth:`mapping.filter.edges.EdgeProposals.propose`). When the spatial prior of eq. 8-9
proposed the same region (source ``place+spatial`` / ``place+grown``), that spatial proposal — the particle's own
estimate, the window of its relative covariance, the nearest pair of nodes — is not matched at all, and with
``place_recognition.submap_fitness`` the appearance match must pass the submap tests, which the spatial one never
had to. A right revisit whose appearance match converges on the right place but fails the chain test (the
current node's own scan has no agreeing chain) is then closed by no particle, although the spatial match would have
closed it: the chain's heading drift stays in the map, and later spatial look-alikes consistent with that drift
can bend it (the case measured on the Intel log is in ``benchmarks/results/notes/issue18-loops.md``, Session 19,
auditintel).

With this option, such a displaced spatial proposal is matched again as it would have been without place
recognition whenever its appearance match does not converge or fails the submap tests, and the re-match is a
spatial proposal (no submap tests, like every spatial proposal); the appearance match's verification is unchanged.
Beyond the ICRA 2014 paper, which has no appearance proposals: this restores the paper's own proposal where the
appearance one did not take its place.
"""

from __future__ import annotations

from collections.abc import Sequence

from mapping.config import SemmapConfig
from mapping.filter.closure_submaps import SubmapVerifier
from mapping.filter.edges import EdgeRound
from mapping.filter.particle import Particle
from mapping.filter.place_verification import is_appearance, passes
from mapping.filter.region_matching import MatchRequest, RegionMatch


def failed_displacing(rnd: EdgeRound, matches: Sequence[RegionMatch], verifier: SubmapVerifier | None,
                      config: SemmapConfig) -> list[int]:
    """Indices into ``rnd.sampled`` (and ``matches``, its matches) of the appearance matches that displaced a
    spatial proposal (``rnd.displaced``) and will not become constraints: not converged, or (with a ``verifier``,
    :func:`~mapping.filter.place_verification.place_verifier`) refused by the submap tests."""
    out = []
    for k, (rj, m) in enumerate(zip(rnd.sampled, matches)):
        if rj not in rnd.displaced or not is_appearance(rnd.sources.get(rj)):
            continue
        if not m.result.converged or (
            verifier is not None
            and not passes(verifier.verify(m.ref_node, m.cur_node, m.result.pose, rnd.windows[rj][0]), config)
        ):
            out.append(k)
    return out


def spatial_request(p: Particle, rnd: EdgeRound, rj: int, *, nearest_pair: bool) -> MatchRequest:
    """The match the spatial prior would have asked for R_i–``rj``: from the particle's estimate, in the window of
    the two nodes' covariance, anchored at the spatial proposal's nodes (as :meth:`ClosureCheck.verify` builds it)."""
    (ni, nj), window = rnd.displaced[rj]
    topo = p.topology
    return MatchRequest(topo.members[rnd.region], topo.members[rj], p.est, window, ref_anchor=nj,
                        cur_anchor=ni if nearest_pair else None)
