"""``POST /api/jobs/communities``: an urban route folder as a job; the result equals ``run_communities`` on it."""

from __future__ import annotations

import json

import numpy as np
from service_helpers import route_archive, wait_for_job


def test_communities_job_equals_the_library(server, tmp_path) -> None:
    from mapping.config import UrbanConfig
    from mapping.urban.pipeline import run_communities
    from mapping.urban.synthetic_route import simulate_route

    root = tmp_path / "route"
    simulate_route(root, rng=np.random.default_rng(0), n_frames=120, n_areas=3, width=160, height=120)
    c = server.client()
    r = c.post(
        "/api/jobs/communities", files={"file": ("route.tar.gz", route_archive(root))},
        data={"algorithm": "louvain", "resolution": "1.0", "seed": "3"},
    )  # fmt: skip
    assert r.status_code == 202, r.text
    job = r.json()["job"]
    row = wait_for_job(c, job)
    assert row["state"] == "done", row
    got = c.get(f"/api/jobs/{job}/result").json()
    want = run_communities(root, settings=UrbanConfig(algorithm="louvain", resolution=1.0, seed=3))
    expected = json.loads(want.model_dump_json(exclude_none=True))
    assert got["communities"] == expected["communities"] and got["modularity"] == expected["modularity"]
    bad = c.post("/api/jobs/communities", files={"file": ("r.tar.gz", b"x")}, data={"graph": "complete"})
    assert bad.status_code == 422 and bad.json()["detail"].startswith("graph: Input should be 'dense' or 'knn'")
