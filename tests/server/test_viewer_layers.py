"""The viewer's other layers (issue 21 item 1), read back from viser's scene: region edges as thin arcs between the
two regions' closest nodes (not lines between label anchors across the map), every scan of the ML particle as a
point cloud (off by default), the other particles' trajectories with their weights, and the robot's pose."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from viewer_helpers import in_process_session, viser_client, wait_for

from mapping.geometry import transform_points


def test_region_edges_join_the_regions_closest_nodes_as_thin_arcs(tmp_path: Path, tour_records: list[dict]) -> None:
    from server.scene import ARC_STEPS
    from server.viewer import EDGE_THICKNESS, SessionViewer

    with in_process_session(tmp_path, tour_records, particles=2) as live:
        ml = live.query(lambda snap: snap.ml)
        assert ml.region_edges, "the tour's ML particle has no region edge"
        viewer = SessionViewer(live)
        try:
            handle = viewer.shared.handles["/region_edges"]
            assert handle.visible is True and handle.thickness <= 0.02 == EDGE_THICKNESS
            segs = np.asarray(handle.points, dtype=np.float64)
            assert segs.shape == (ARC_STEPS * len(ml.region_edges), 2, 3)
            for k, (a, b) in enumerate(ml.region_edges):
                arc = segs[k * ARC_STEPS : (k + 1) * ARC_STEPS]
                np.testing.assert_allclose(arc[1:, 0], arc[:-1, 1])  # one connected polyline
                xa, xb = ml.poses[list(ml.region(a).nodes), :2], ml.poses[list(ml.region(b).nodes), :2]
                gap = np.linalg.norm(xa[:, None] - xb[None], axis=2)
                # Its ends are the two regions' closest nodes: the boundary between them, not their centres.
                ends = arc[0, 0, :2], arc[-1, 1, :2]
                assert np.linalg.norm(xa - ends[0], axis=1).min() < 1e-4 and np.linalg.norm(xb - ends[1], axis=1).min() < 1e-4
                assert abs(np.linalg.norm(ends[1] - ends[0]) - gap.min()) < 1e-4
                # It rises off the ground in between (an arc, not a wall along the floor) and stays low.
                assert arc[:, :, 2].max() > arc[0, 0, 2] + 0.05 and arc[:, :, 2].max() < 0.2 + 0.1 * gap.min() + 0.06
        finally:
            viewer.close()


def test_all_scans_ghost_weights_and_robot_pose(tmp_path: Path, tour_records: list[dict]) -> None:
    from server.scene import ALL_SCANS_MAX_POINTS
    from server.viewer import SessionViewer, ghost_colour

    with in_process_session(tmp_path, tour_records, particles=3) as live:
        snap = live.query(lambda s: s)
        ml = snap.ml
        viewer = SessionViewer(live)
        try:
            shared = viewer.shared.handles
            # The robot: a frame at the ML particle's last pose, turned by its heading.
            x, y, th = ml.poses[-1]
            np.testing.assert_allclose(np.asarray(shared["/robot"].position)[:2], (x, y), atol=1e-6)
            np.testing.assert_allclose(np.asarray(shared["/robot"].wxyz), (np.cos(th / 2), 0, 0, np.sin(th / 2)), atol=1e-6)
            assert shared["/all_scans"].visible is False  # off by default: the heaviest layer
            with viser_client(viewer.port):
                view = wait_for(lambda: next(iter(viewer.views.values()), None), "the client's view")
                assert view.layer["all scans"].value is False
                view.layer["all scans"].value = True
                own = view.painter.handles["/all_scans"]
                assert own.visible is True
                every = np.vstack([transform_points(ml.poses[n.id], n.points) for n in snap.nodes if len(n.points)])
                stride = int(np.ceil(len(every) / ALL_SCANS_MAX_POINTS))
                np.testing.assert_allclose(np.asarray(own.points)[:, :2], every[::stride], atol=1e-4)
                assert len(np.asarray(own.points)) > 10 * len(snap.nodes[-1].points)  # every node's, not the last
                # Ghosts: every other particle's trajectory, labelled with its weight, darker the heavier.
                view.ghosts.value = True
                labels = view.painter.ghost_labels
                others = [i for i, p in enumerate(snap.particles) if p is not ml]
                assert sorted(labels) == others
                top = max(snap.particles[i].weight for i in others)
                colours = np.asarray(view.painter.handles["/ghosts"].colors).reshape(-1, 3)
                for k, i in enumerate(others):
                    assert labels[i].text == f"particle {i} · weight {snap.particles[i].weight:.2f}"
                    np.testing.assert_allclose(np.asarray(labels[i].position)[:2], snap.particles[i].poses[-1, :2], atol=1e-6)
                    seg = colours[2 * k * (len(snap.nodes) - 1)]
                    assert tuple(int(c) for c in seg) == ghost_colour(snap.particles[i].weight / top)
                view.ghosts.value = False
                assert view.painter is not None and not view.painter.ghost_labels
        finally:
            viewer.close()
