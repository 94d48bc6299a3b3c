"""The viewer's time slider shows what the filter believed at node n (issue 21 item 2): the regions, labels, region
edges and poses of the ML particle it held then, the same as a replay of the session's log stopped at node n, not
the final map cut at n."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
from test_community_viewer_scene import GL_ARGS
from test_tour_page_browser import CHROMIUM
from viewer_helpers import in_process_session, viser_client, wait_for

from mapping.events import event_from_record
from mapping.semantic_graph import SemanticGraphMapper
from mapping.snapshot import HISTORY_POSE_TOLERANCE, ParticleSnapshot

TIMES = (3, 8, 20, 28)  # nodes; on this tour the final map cut at 8 and at 28 has one region more than the filter had


def replay_stopped_at(records: list[dict], config, times: tuple[int, ...]) -> dict[int, ParticleSnapshot]:  # type: ignore[no-untyped-def]
    """The ML particle of a fresh mapper fed ``records`` in order, read as each of ``times`` nodes is reached."""
    mapper = SemanticGraphMapper(config)
    out: dict[int, ParticleSnapshot] = {}
    for record in records:
        event = event_from_record(record)
        if event is None:
            continue
        mapper.push(event)
        n = len(mapper.nodes)
        if n in times and n not in out:
            out[n] = mapper.snapshot().ml
        if len(out) == len(times):
            break
    return out


def test_the_time_slider_shows_the_filter_at_node_n_as_a_replay_stopped_there(tmp_path: Path, tour_records: list[dict]) -> None:
    from server.live_session import session_config
    from server.viewer import SessionViewer

    with in_process_session(tmp_path, tour_records, particles=2) as live:
        replayed = replay_stopped_at(tour_records, session_config(live.row), TIMES)
        assert sorted(replayed) == list(TIMES)
        final = live.host._core.mapper.snapshot().ml  # noqa: SLF001 (the in-process host of this test)
        # The test means something only where the final map cut at n differs from what the filter had at n.
        cut_differs = [n for n in TIMES if len(set(final.region_of[:n])) != len(replayed[n].regions)]
        assert cut_differs, "on this tour the final map cut short equals the filter's past belief: pick other times"
        from server.scene import scene_state

        # What the viewer host receives over its pipe for a past node (pickled): the arrays of then, and its grid.
        state, grid = pickle.loads(pickle.dumps(live.query(scene_state, None, 8, 0.1, True)))
        assert state.past and state.n_shown == 8 and len(state.pies) == len(replayed[8].regions) and grid is not None
        assert 0 < len(state.all_scans) and np.allclose(state.pose, replayed[8].poses[7], atol=HISTORY_POSE_TOLERANCE[0])
        viewer = SessionViewer(live)
        try:
            with viser_client(viewer.port):
                view = wait_for(lambda: next(iter(viewer.views.values()), None), "the client's view")
                view.follow.value = False
                for n in TIMES:
                    view.time.value = n  # what a browser's slider sets
                    painter = wait_for(lambda: view.painter, "the view's own scene")
                    then = replayed[n]
                    regions = sorted({r.id for r in then.regions})
                    # The labels drawn (visible ones: the hidden ones shadow shared labels) are the regions of then.
                    shown = sorted(r for r, h in painter.labels.items() if h.visible)
                    assert shown == regions, f"node {n}: labels of regions {shown}, the filter had {regions}"
                    for r in regions:
                        name = then.labels[int(np.argmax(then.region(r).labels))].replace("_", " ")
                        assert painter.labels[r].text.startswith(f"R{r} {name}"), (n, r, painter.labels[r].text)
                    assert f"{len(regions)} regions" in view.status.content and f"node {n} of" in view.status.content
                    # Nodes at the poses of then, coloured by the region each node was in then.
                    nodes = np.asarray(painter.handles["/nodes"].points)
                    assert len(nodes) == n
                    assert np.hypot(*(nodes[:, :2] - then.poses[:n, :2]).T).max() <= HISTORY_POSE_TOLERANCE[0] + 1e-5
                    assert len(painter.handles["/region_edges"].points) == 8 * len(then.region_edges) or not then.region_edges
                # Back to live: the status says so and the view follows the shared scene again.
                view.follow.value = True
                assert view.painter is None
        finally:
            viewer.close()


def test_the_history_read_back_after_the_run_is_the_ml_particle_of_each_step(tour_records: list[dict]) -> None:
    """The snapshot's history, read back after the whole run (and ``finish``), gives at every node the ML particle
    as the mapper held it right after that node: region ids, members, edges, distributions (float32), poses (within
    the tolerance). So the deltas and keyframes rebuild every step, and later steps do not rewrite earlier ones."""
    from server.live_session import session_config
    from server.store import SessionRow

    config = session_config(SessionRow("s1", "", 0.0, 2, 0, True))
    mapper = SemanticGraphMapper(config)
    held: dict[int, ParticleSnapshot] = {}
    for record in tour_records:
        event = event_from_record(record)
        if event is not None and mapper.push(event):
            held[len(mapper.nodes)] = mapper.snapshot().ml
    mapper.finish()
    history = mapper.snapshot().history
    assert history is not None and history.count == len(mapper.nodes) == len(held) >= 20
    for n, now in held.items():
        then = history.at(n)
        assert (then.id, then.region_of, then.region_edges) == (now.id, now.region_of, now.region_edges), n
        for a, b in zip(then.regions, now.regions, strict=True):
            assert (a.id, a.nodes) == (b.id, b.nodes)
            np.testing.assert_allclose(a.category, b.category, atol=1e-6)
            np.testing.assert_allclose(a.labels, b.labels, atol=1e-6)
        assert np.hypot(*(then.poses[:, :2] - now.poses[:, :2]).T).max() <= HISTORY_POSE_TOLERANCE[0], n
    assert history.region_counts() == tuple(len(held[n].regions) for n in sorted(held))


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (scripts/test.sh installs it)")
def test_the_slider_moved_in_chromium_says_the_region_count_of_a_replay_stopped_there(tmp_path: Path,
                                                                                      tour_records: list[dict]) -> None:  # fmt: skip
    """In the browser: the time slider moved with the keyboard to node 8 makes the view say the region count the
    filter had at node 8 (a replay of the log stopped there), which the final map cut at 8 does not have."""
    from playwright.sync_api import expect, sync_playwright

    from server.live_session import session_config
    from server.viewer import SessionViewer

    n = 8
    with in_process_session(tmp_path, tour_records, particles=2) as live:
        then = replay_stopped_at(tour_records, session_config(live.row), (n,))[n]
        final = live.host._core.mapper.snapshot().ml  # noqa: SLF001 (the in-process host of this test)
        assert len(set(final.region_of[:n])) != len(then.regions)  # the cut-short map would say another count
        total = len(final.region_of)
        viewer = SessionViewer(live)
        try:
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=GL_ARGS, headless=True)
                try:
                    page = browser.new_page(viewport={"width": 1400, "height": 900})
                    page.goto(f"http://127.0.0.1:{viewer.port}/")
                    view = wait_for(lambda: next(iter(viewer.views.values()), None), "the browser's view")
                    expect(page.get_by_text(f"{total} nodes")).to_be_visible()  # the live status line
                    view.follow.value = False
                    thumb = page.get_by_role("slider")
                    thumb.focus()
                    thumb.press("Home")
                    for _ in range(n):
                        thumb.press("ArrowRight")
                    wait_for(lambda: view.time.value == n, "the slider's value at the server")
                    status = page.get_by_text("the filter's belief then")
                    expect(status).to_contain_text(f"node {n} of {total}")
                    expect(status).to_contain_text(f"{len(then.regions)} regions")
                finally:
                    browser.close()
        finally:
            viewer.close()
