"""The viewer's category pies: one per ML region, each wedge's angle the region's category probability (in the scene
state and in the meshes placed in viser's scene), a legend of every category drawn, readable names and a scale bar."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from viewer_helpers import in_process_session, viser_client, wait_for

from mapping.snapshot import MapSnapshot


def _snap_and_scene(snap: MapSnapshot) -> tuple[MapSnapshot, Any]:
    from server.scene import scene_state

    return snap, scene_state(snap, None, None, None)[0]


def _centre_angles(verts: np.ndarray, faces: np.ndarray, centres: np.ndarray) -> float:
    """Sum of the fan triangles' angles at the pie centre they start from (vertex 0 of each face)."""
    tri = verts[faces]
    assert np.min(np.linalg.norm(tri[:, 0, None, :2] - centres[None, :, :], axis=2), axis=1).max() < 1e-4
    u, v = tri[:, 1, :2] - tri[:, 0, :2], tri[:, 2, :2] - tri[:, 0, :2]
    cross, dot = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0], (u * v).sum(axis=1)
    return float(np.arctan2(cross, dot).sum())


def test_one_pie_per_ml_region_with_wedges_of_its_category_distribution(tmp_path: Path, tour_records: list[dict]) -> None:
    from server.scene import category_colour
    from server.viewer import SessionViewer

    with in_process_session(tmp_path, tour_records) as live:
        snap, state = live.query(_snap_and_scene)
        ml = snap.ml
        regions = sorted({r for r in ml.region_of})
        assert len(regions) >= 2 and [pie.region for pie in state.pies] == regions
        used: set[int] = set()
        spreads = []
        for pie in state.pies:
            cat = np.asarray(ml.region(pie.region).category, dtype=np.float64)
            assert abs(cat.sum() - 1.0) < 1e-6  # a distribution: wedge angle = probability x 2 pi
            span = np.zeros(len(cat))
            for j, a0, a1 in pie.wedges:
                span[j] = (a1 - a0) / (2 * np.pi)
            np.testing.assert_allclose(span, cat, atol=1e-6, rtol=0)
            # The wedges tile the disc in order, without gaps or overlaps.
            np.testing.assert_allclose([w[1] for w in pie.wedges[1:]], [w[2] for w in pie.wedges[:-1]], atol=1e-12)
            assert pie.wedges[0][1] == 0.0 and abs(pie.wedges[-1][2] - 2 * np.pi) < 1e-9
            members = [i for i in ml.region(pie.region).nodes if i < len(snap.nodes)]
            np.testing.assert_allclose(pie.centre, ml.poses[members, :2].mean(axis=0), atol=1e-9)
            used |= {j for j, _, _ in pie.wedges}
            spreads.append(cat.max() - cat.min())
        assert max(spreads) > 0.05  # the tour's utterances moved some region off the uniform prior
        # The legend lists every category drawn, with its fixed colour.
        assert state.legend == [(ml.categories[j], category_colour(j)) for j in sorted(used)]
        # Labels: the region's name and category in words, no snake_case, no block characters.
        for _, _, text in state.labels:
            assert "_" not in text and "█" not in text and text.startswith("R")
        assert len(state.scale_bar) == 1 + 6 and abs(np.ptp(state.scale_bar[:, :, 0]) - 5.0) < 1e-9

        viewer = SessionViewer(live)
        try:
            h = viewer.shared.handles
            # Each category's mesh in the scene: its fan triangles' angles add up to 2 pi x the sum over regions.
            centres = np.array([pie.centre for pie in state.pies])
            for j in range(len(ml.categories)):
                mesh = h[f"/pies/c{j}"]
                want = sum(2 * np.pi * float(ml.region(r).category[j]) for r in regions)
                if j in used:
                    assert mesh.visible is True and tuple(int(c) for c in mesh.color) == category_colour(j)
                    got = _centre_angles(np.asarray(mesh.vertices, float), np.asarray(mesh.faces), centres)
                    assert abs(got - want) < 1e-4
                else:
                    assert mesh.visible is False
            assert h["/scale_bar"].visible is True
            with viser_client(viewer.port):
                view = wait_for(lambda: next(iter(viewer.views.values()), None), "the client's view")
                assert "pies" in view.layer and "scale bar" in view.layer
                shown = {name for name, sw in view.legend.items() if sw.visible}
                assert shown == {name for name, _ in state.legend}
                for name, colour in state.legend:
                    assert tuple(view.legend[name].value) == colour
                view.layer["pies"].value = False  # this user's own scene hides the pies
                assert all(not view.painter.handles[f"/pies/c{j}"].visible for j in range(len(ml.categories)))
                assert h[f"/pies/c{min(used)}"].visible is True  # the shared scene keeps them
        finally:
            viewer.close()
