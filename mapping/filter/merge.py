"""Step 1c of Algorithm 1: merge newly connected regions (ICRA 2014 §IV-A.3).

"...whether it is possible to merge with each region to which it is connected": R_i is merge-tested against the
regions just connected to it by an accepted edge (:mod:`mapping.filter.closures`) and, with
``merge.adjacent_overlap``, against the regions already adjacent to it that look alike by the bisection's
own similarity. A test passes when a share of the smaller region's laser points lies near the larger's after the
scan match (:func:`explains`); every region that passes joins one
region (the best-fitting keeps its id), so a revisit spanning two earlier regions of one place unites them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from mapping.config import MergeConfig, SemmapConfig
from mapping.filter.closures import AcceptedEdge, emit_match
from mapping.filter.edges import EdgeRound, anchor_node, search_window, summed_cov
from mapping.filter.hallway_merge import hallway_refused, place_refused
from mapping.filter.label_merge import label_conflict
from mapping.filter.merge_covisibility import region_covisibility, sees_each_other
from mapping.filter.particle import Particle
from mapping.filter.peeks import split_off
from mapping.filter.region_matching import MatchRequest, RegionMatch
from mapping.filter.shared_evidence import SharedEvidence
from mapping.geometry import inverse, transform_points
from mapping.trace import RegionsMerged, Trace


def explains(match: RegionMatch, n_cur: int, n_ref: int, *, config: MergeConfig, share: float | None = None) -> bool:
    """The merge test: a ``share`` (default ``overlap``) of the smaller region's points (``n_cur`` and
    ``n_ref`` nodes) lies within ``radius`` of the larger's after alignment by ``match``."""
    if n_cur <= n_ref:
        small = transform_points(match.result.pose, match.cur_cloud)
        large = match.ref_cloud
    else:
        small = transform_points(inverse(match.result.pose), match.ref_cloud)
        large = match.cur_cloud
    if len(small) == 0 or len(large) == 0:
        return False
    d, _ = cKDTree(large).query(small, distance_upper_bound=config.radius)
    return float(np.isfinite(d).mean()) >= (config.overlap if share is None else share)


def similar(
    p: Particle, a: list[int], b: list[int], ma: int, mb: int, *, config: SemmapConfig, evidence: SharedEvidence,
    threshold: float | None = None,
) -> bool:
    """Whether two regions are one place by the bisection's own similarity: the mean similarity of their
    nodes (up to ``region_match.scan_nodes`` of each, nearest to ``ma``/``mb``) reaches ``threshold`` (default
    ``merge.adjacent_similarity``)."""
    k = config.region_match.scan_nodes

    def nearest(nodes: list[int], centre: int) -> list[int]:
        d = ((p.est[nodes, :2] - p.est[centre, :2]) ** 2).sum(axis=1)
        return [nodes[int(i)] for i in np.argsort(d, kind="stable")[:k]]

    na, nb = nearest(a, ma), nearest(b, mb)
    sim = np.mean([evidence.similarity.overlap(i, j, p.est) for i in na for j in nb])
    return bool(sim >= (config.merge.adjacent_similarity if threshold is None else threshold))


def colocated_share(small: ArrayLike, large: ArrayLike, *, radius: float) -> float:
    """The share of the positions ``small`` ``(n, 2)`` within ``radius`` of one of ``large`` ``(m, 2)``
    (``merge.colocation``; 0 when either is empty).

    Deviation from §IV-A.3, which merges whatever the scans explain: two rooms joined by a wide opening, or
    two stretches of one open floor, explain each other's laser points, since the laser sees across, and
    their regions merge although the robot never stood in the one where it stood in the other. Two visits
    of one place put their nodes in the same places."""
    a = np.asarray(small, dtype=float).reshape(-1, 2)
    b = np.asarray(large, dtype=float).reshape(-1, 2)
    if len(a) == 0 or len(b) == 0:
        return 0.0
    d = cKDTree(b).query(a, distance_upper_bound=radius)[0]
    return float(np.isfinite(d).mean())


class RegionMerge:
    """Merges R_i, after its proposal round, into the regions whose laser points explain it."""

    def __init__(self, config: SemmapConfig, evidence: SharedEvidence, trace: Trace) -> None:
        self.config = config
        self.evidence = evidence
        self.trace = trace

    def merge(self, p: Particle, rnd: EdgeRound, accepted: list[AcceptedEdge]) -> None:
        """Merge R_i (``rnd.region``) into the regions just connected by an ``accepted`` edge and (with
        ``adjacent_overlap``) the neighbours it had before the round that look alike."""
        cfg = self.config.merge
        topo = p.topology
        ri, mi = rnd.region, rnd.mean_node
        # Regions already connected to R_i (through consecutive nodes) are merge-tested too when
        # ``adjacent_overlap`` is set (eq. 7a proposes only new edges, but §IV-A.3 tests "each region to
        # which it is connected"): a revisit that starts right where the old visit's region ended is adjacent to
        # it. Neighbouring rooms also see into each other through their door, so these merges need a stricter
        # share of explained points than a revisit found by a proposed edge.
        adjacent: list[tuple[int, RegionMatch]] = []
        if cfg.adjacent_overlap is not None:
            gated: list[tuple[int, MatchRequest]] = []
            for rj in sorted(rnd.existing - {rnd.excluded}):
                mj = anchor_node(p, rj, mi, self.config.edges)
                # The similarity gate reads cached overlaps; the region match is a correlative search: gate first.
                if not self._similar(p, topo.members[ri], topo.members[rj], mi, mj):
                    continue
                window = search_window(summed_cov(p, mi, mj), self.config.search_window)
                gated.append((rj, MatchRequest(topo.members[ri], topo.members[rj], p.est, window, ref_anchor=mj)))
            found = self.evidence.matching.match_regions_many([req for _, req in gated])
            if self.trace:
                for (rj, _), match in zip(gated, found):
                    emit_match(self.trace, p, ri, rj, "adjacent", match)
            adjacent = [(rj, match) for (rj, _), match in zip(gated, found) if match.result.converged]
        size_i = len(topo.members[ri])
        target: int | None = None
        gate = cfg.edge_similarity
        tests: list[tuple[int, RegionMatch, float | None, Literal["accepted_edge", "adjacent"]]] = [
            (rj, m, cfg.overlap, "accepted_edge")
            for rj, m, ni, nj in accepted
            if gate is None or self._similar(p, topo.members[ri], topo.members[rj], ni, nj, threshold=gate)
        ]
        tests += [(rj, m, cfg.adjacent_overlap, "adjacent") for rj, m in adjacent]
        if cfg.door_refusal:
            tests = [t for t in tests if not self._behind_door(topo.members[ri], topo.members[t[0]])]
        for rj, match, share, test in sorted(tests, key=lambda a: -a[1].result.fitness):
            if not explains(match, size_i, len(topo.members[rj]), config=cfg, share=share):
                continue
            keep, absorb = (rj, ri) if target is None else (target, rj)
            if cfg.colocation is not None and not self._colocated(p, topo.members[keep], topo.members[absorb]):
                continue
            if cfg.label_overlap is not None and label_conflict(p.semantics, keep, absorb,
                                                                min_overlap=cfg.label_overlap):
                continue  # beyond the paper: a heard label stays off a disagreeing neighbour (label_merge.py)
            if cfg.edge_covisible is not None and not sees_each_other(
                    p, topo.members[keep], topo.members[absorb], threshold=cfg.edge_covisible, evidence=self.evidence):
                continue  # beyond the paper: two regions that barely see each other stay apart (merge_covisibility.py)
            if cfg.hallway_gap_places and cfg.hallway_gap is not None and cfg.hallway_gap_covisible is not None:
                if place_refused(p, p.semantics, topo.members, keep, absorb, gap=cfg.hallway_gap,
                                 covisible=cfg.hallway_gap_covisible, evidence=self.evidence):
                    continue  # beyond the paper: each place of a two-place region judged on its own (hallway_merge.py)
            elif cfg.hallway_gap is not None and hallway_refused(
                    p.semantics, keep, absorb, sizes=(len(topo.members[keep]), len(topo.members[absorb])),
                    gap=cfg.hallway_gap, covisible=cfg.hallway_gap_covisible,
                    share=lambda: region_covisibility(p, topo.members[keep], topo.members[absorb], evidence=self.evidence)):
                continue  # beyond the paper: a room stays out of the corridor the appearance tells it from (hallway_merge.py)
            target = keep
            topo.merge(keep, absorb)
            p.semantics.merge(keep, absorb)
            p.merges += 1
            if self.trace:
                self.trace.emit(RegionsMerged(particle=p.id, keep=keep, absorb=absorb, test=test))

    def merge_halls(self, p: Particle) -> None:
        """``merge.uniform_hall``, once at the end of the tour (:meth:`SemanticGraphMapper.finish`): two regions
        merge when the path crosses between them only where the hall goes on as wide on both sides
        (:meth:`Passages.uniformity` within ``ln(regions.uniform_ratio)``: a hall cut in two), or when both run
        along a hall of one width (:meth:`Passages.hall_width`) and either the path crosses between them through
        no narrowing (every crossing at least the hall's width over ``regions.uniform_ratio``: round a corner) or
        a ``uniform_hall`` share of the smaller one's nodes lies within ``uniform_hall_radius`` of the larger's
        (:func:`colocated_share`: two visits of one stretch of hall); repeated until no pair qualifies, the larger
        region keeping its id.

        Deviation from §IV-A.3, which merges only what a converged scan match explains: eq. 6 cuts a long hall
        anywhere along it (its nodes do not all see each other), and the match of two visits of a hall is
        degenerate along it (two parallel walls), so the pieces stay apart and close places end up more than one
        region hop apart. At the end, so the run itself (its proposals, matches and draws) is the paper's: a
        merge only contracts the region graph, which brings no two regions farther apart."""
        cfg = self.config.merge
        assert cfg.uniform_hall is not None
        topo = p.topology
        passages = self.evidence.similarity.passages
        door = self.config.doorways.width
        limit = float(np.log(self.config.regions.uniform_ratio))

        def width(nodes: list[int]) -> float | None:
            return passages.hall_width(nodes, door_width=door, ratio=self.config.regions.uniform_ratio,
                                       share=cfg.uniform_hall_share, min_stretches=cfg.uniform_hall_stretches)

        def one_hall(ma: list[int], mb: list[int]) -> bool:
            change = passages.uniformity([*ma, *mb], mb, door_width=door, reach=self.config.regions.uniform_reach)
            if change is not None and change <= limit:
                return True
            wa, wb = width(ma), width(mb)
            if wa is None or wb is None or abs(np.log(wa / wb)) > limit:
                return False
            narrowest = passages.narrowest_crossing([*ma, *mb], mb)
            if narrowest is not None and narrowest >= min(wa, wb) / self.config.regions.uniform_ratio:
                return True  # along one hall through no narrowing (a corner: the clearance reads the next leg)
            small, large = (ma, mb) if len(ma) <= len(mb) else (mb, ma)
            share = colocated_share(p.est[small, :2], p.est[large, :2], radius=cfg.uniform_hall_radius)
            return share >= cfg.uniform_hall

        if cfg.uniform_hall_rooms:
            for r in [r for r in topo.regions() if topo.members[r]]:
                others = [topo.members[b] for b in topo.regions() if b != r and topo.members[b]]
                self._split_rooms(p, r, lambda rest, others=others: any(one_hall(rest, mb) for mb in others))
        while True:
            regions = [r for r in topo.regions() if topo.members[r]]
            pair = next(((a, b) for k, a in enumerate(regions) for b in regions[k + 1:]
                         if one_hall(topo.members[a], topo.members[b])), None)
            if pair is None:
                return
            keep, absorb = sorted(pair, key=lambda r: (-len(topo.members[r]), r))
            if self.trace:  # outside a proposal round: emitted before the merge, so observers see both regions
                self.trace.emit(RegionsMerged(particle=p.id, keep=keep, absorb=absorb, test="uniform_hall"))
            topo.merge(keep, absorb)
            p.semantics.merge(keep, absorb)
            p.merges += 1

    def _split_rooms(self, p: Particle, region: int, joins: Callable[[list[int]], bool]) -> list[int]:
        """``merge.uniform_hall_rooms``: the rooms the robot went into from ``region`` through a doorway and came
        back out of by the same one (:meth:`Passages.excursions`, ``regions.min_nodes`` (at least 2) to
        ``regions.excursion_max_nodes`` nodes, ``regions.excursion_door_distance``) become regions of their own,
        when the rest of ``region`` then ``joins`` another region as one hall (the hall merge's test); returns the
        new regions.

        Deviation from eq. 6, whose draw may leave a room in the hall's region however clean the door cut (one
        draw per node, P = 1/(1+α Nc³), each of them refused): the hall merge would then read the hall piece and
        its room as one region that runs along no hall, and leave the hall in pieces (and the room in the hall).
        The doorway driven through in and back out says the room is a place of its own whatever the draws were;
        the split is made only where it lets the hall merge join the rest to another piece of hall (elsewhere the
        run's regions are left as they are)."""
        rc = self.config.regions
        members = p.topology.members[region]
        rooms = self.evidence.similarity.passages.excursions(
            members, p.est[:, :2], door_width=self.config.doorways.width, door_distance=rc.excursion_door_distance,
            min_nodes=max(rc.min_nodes, 2), max_nodes=rc.excursion_max_nodes,
        )  # fmt: skip
        inside = {n for room in rooms for n in room}
        if not rooms or not joins([n for n in members if n not in inside]):
            return []
        return [split_off(p, room, trace=self.trace) for room in rooms]

    def _colocated(self, p: Particle, a: list[int], b: list[int]) -> bool:
        """Whether regions ``a`` and ``b`` share places (``merge.colocation``, :func:`colocated_share`)."""
        cfg = self.config.merge
        assert cfg.colocation is not None
        small, large = (a, b) if len(a) <= len(b) else (b, a)
        share = colocated_share(p.est[small, :2], p.est[large, :2], radius=cfg.colocation_radius)
        return share >= cfg.colocation

    def _behind_door(self, a: list[int], b: list[int]) -> bool:
        """Whether the robot's path went between regions ``a`` and ``b`` (consecutive nodes) and only through
        doorways (``merge.door_refusal``). Deviation from §IV-A.3, which merges whatever the scans explain: a room
        beside a corridor is explained by the corridor's cloud (the corridor saw into it through the door), and two
        corridor wings joined by a door look alike; the door the robot drove through between them says they are
        two places."""
        width = self.evidence.similarity.passages.crossing([*a, *b], b)
        return width is not None and width < self.config.doorways.width

    def _similar(
        self, p: Particle, a: list[int], b: list[int], ma: int, mb: int, *, threshold: float | None = None
    ) -> bool:
        return similar(p, a, b, ma, mb, config=self.config, evidence=self.evidence, threshold=threshold)
