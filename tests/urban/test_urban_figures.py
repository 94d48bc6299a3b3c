"""Pictures of a community result (similarity matrix, route, thumbnails) and the files a job keeps."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from mapping.urban.classes import ClassTable
from mapping.urban.figures import (
    colourise_labels,
    community_colours,
    route_layout,
    similarity_image,
    similarity_matrix,
    thumbnail_frames,
)


def test_community_colours_are_stable_and_distinct() -> None:
    c = community_colours(np.array([0, 1, 2, 3, 4, 5, 0]))
    assert c.dtype == np.uint8 and c.shape == (7, 3)
    assert (c[0] == c[6]).all() and len({tuple(x) for x in c[:6]}) == 6


def test_layout_without_poses_runs_back_and_forth_along_the_index() -> None:
    xy, from_poses = route_layout(np.full((250, 4), np.nan), 250, row=100)
    assert not from_poses and xy.shape == (250, 2)
    steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    # Neighbours in time stay neighbours: 1 m along a row, 10 m to the next row's first frame.
    assert set(np.round(steps, 6)) == {1.0, 10.0} and np.count_nonzero(steps == 10.0) == 2
    assert tuple(xy[99]) == (99.0, 0.0) and tuple(xy[100]) == (99.0, -10.0) and tuple(xy[199]) == (0.0, -10.0)
    poses = np.column_stack([np.arange(5.0), np.ones(5), np.zeros(5), np.zeros(5)])
    xy, from_poses = route_layout(poses, 5)
    assert from_poses and (xy == poses[:, :2]).all()


def test_similarity_image_has_a_bright_diagonal_and_community_strips() -> None:
    rng = np.random.default_rng(0)
    desc = np.abs(rng.normal(size=(30, 12))).astype(np.float32)
    sim, shown = similarity_matrix(desc, "l2")
    assert sim.shape == (30, 30) and (shown == np.arange(30)).all()
    np.testing.assert_allclose(np.diag(sim), 1.0, atol=1e-5)
    membership = np.repeat([0, 1, 2], 10)
    img = similarity_image(sim, membership, strip=12)
    assert img.shape == (42, 42, 3)
    brightest = cv2.cvtColor(cv2.applyColorMap(np.array([[255]], np.uint8), cv2.COLORMAP_VIRIDIS), cv2.COLOR_BGR2RGB)[0, 0]
    assert (img[12 + np.arange(30), 12 + np.arange(30)] == brightest).all()
    assert (img[0, 12:] == community_colours(membership)).all() and (img[12:, 0] == community_colours(membership)).all()
    # Above max_frames every s-th frame is shown.
    sim, shown = similarity_matrix(desc, "l2", max_frames=10)
    assert sim.shape == (10, 10) and (shown == np.arange(0, 30, 3)).all()


def test_colourised_labels_use_camvid_colours() -> None:
    table = ClassTable()
    lab = np.full((4, 8), 4, np.uint8)  # road
    lab[0, 0] = 255  # unlabelled
    lab[1, :] = 0  # sky
    rgb = colourise_labels(lab, table, width=None)
    assert tuple(rgb[2, 3]) == (128, 64, 128) and tuple(rgb[0, 0]) == (0, 0, 0) and tuple(rgb[1, 5]) == (128, 128, 128)
    assert colourise_labels(lab, table, width=16).shape == (8, 16, 3)


def test_thumbnails_spread_over_each_community() -> None:
    m = np.array([0] * 10 + [1] * 2 + [0] * 10 + [2])
    t = thumbnail_frames(m, per_community=4)
    # Community 0 holds frames 0-9 and 12-21: positions 0, 6, 13, 19 of its 20 frames.
    assert t[0] == [0, 6, 15, 21] and t[1] == [10, 11] and t[2] == [22]


def test_result_files_and_viewer_of_a_route_without_poses(tmp_path: Path) -> None:
    """A monocular route without poses (as CamVid): frames laid out along the index, viewer coloured by community."""
    from mapping.config import UrbanConfig
    from mapping.urban.pipeline import run_communities
    from mapping.urban.result_files import INDEX, ResultLayout, write_result_files
    from mapping.urban.route import read_route
    from mapping.urban.synthetic_route import simulate_route
    from server.urban_viewer import CommunityViewer

    root = tmp_path / "route"
    simulate_route(root, rng=np.random.default_rng(1), n_frames=90, n_areas=3, width=160, height=120)
    lines = [json.loads(x) for x in (root / "frames.jsonl").read_text().splitlines()]
    for rec in lines:
        rec.pop("pose", None)
        rec.pop("gnss", None)
        rec.pop("disparity", None)
    (root / "frames.jsonl").write_text("".join(json.dumps(r) + "\n" for r in lines))
    out = tmp_path / "res"
    out.mkdir()
    res = run_communities(root, settings=UrbanConfig(workers=1, resolution=1.0), index_out=out / INDEX)
    names = write_result_files(out, read_route(root), res.confidence or {})
    layout = ResultLayout.load(out)
    assert not layout.from_poses and layout.xy.shape == (len(lines), 2)
    assert list(layout.membership) == [res.communities[n] for n in layout.names]
    n_comm = int(layout.membership.max()) + 1
    assert sum(n.startswith("thumbs/") for n in names) == sum(min(4, int((layout.membership == c).sum())) for c in range(n_comm))
    viewer = CommunityViewer(out, job_id="test")
    try:
        handle = viewer.server.scene._handle_from_node_name["/route/frames"]  # noqa: SLF001
        pts = np.asarray(handle.points)
        assert pts.dtype == np.float32 and pts.shape == (len(lines), 3)
        np.testing.assert_allclose(pts[:, :2], layout.xy, atol=1e-4)
        assert (np.asarray(handle.colors) == community_colours(layout.membership)).all()
        assert viewer.thumbnails == {c: min(4, int((layout.membership == c).sum())) for c in range(n_comm)}
    finally:
        viewer.close()
