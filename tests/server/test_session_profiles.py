"""``POST /api/sessions {"profile": ...}`` (extension): a session maps with a named config profile, its log jobs
too; an unknown profile is a 422 naming the field and the valid ones; a database from before profiles reads "paper"."""

from __future__ import annotations

from pathlib import Path

from service_helpers import OLD_SESSION_COLUMNS, old_sessions_db, wait_for_job

from mapping.config_profiles import resolve_config
from server.store import Store

#: The sections the robust profile sets, as a semantic map's provenance.config records them.
SECTIONS = ("nodes", "closures", "place_recognition", "weights", "pose_graph")


def _mapper_sections(config: dict) -> dict:
    nodes = {k: v for k, v in config["nodes"].items() if k not in ("odometry_delay_auto", "odometry_delay_s")}
    return {**{s: config[s] for s in SECTIONS}, "nodes": nodes}  # the auto delay is resolved from the log


def test_an_unknown_profile_is_a_422_naming_the_field(server) -> None:
    c = server.client()
    r = c.post("/api/sessions", json={"profile": "nosuch"})
    assert (r.status_code, r.json()) == (422, {"detail": "profile: 'nosuch' is not a profile (the profiles: paper, robust)"})
    assert c.post("/api/sessions", json={}).json()["profile"] == "paper"


def test_a_robust_session_and_its_log_job_map_with_the_profile(server, tour_archive) -> None:
    c = server.client()
    sid = c.post("/api/sessions", json={"particles": 2, "profile": "robust"}).json()["id"]
    assert c.get(f"/api/sessions/{sid}").json()["profile"] == "robust"
    with tour_archive.open("rb") as fh:
        job = c.post(f"/api/sessions/{sid}/log", files={"file": (tour_archive.name, fh)}).json()["job"]
    assert wait_for_job(c, job, timeout_s=600)["state"] == "done"
    got = c.get(f"/api/sessions/{sid}/map")
    assert got.status_code == 200, (got.status_code, got.text, server.log_text()[-6000:])
    recorded = got.json()["provenance"]["config"]
    robust = resolve_config("robust").for_run(particles=2, seed=0).model_dump(mode="json")
    assert _mapper_sections(recorded) == _mapper_sections(robust)
    # The upload's delay is estimated first and mapped with, as the CLI does (docs/rest-api.md;
    # tests/server/test_session_odometry_delay.py): the tour's stamps are on time.
    delay = c.get(f"/api/sessions/{sid}").json()["odometry_delay_s"]
    assert (recorded["nodes"]["odometry_delay_auto"], recorded["nodes"]["odometry_delay_s"]) == (False, delay)
    assert _mapper_sections(recorded) != _mapper_sections(resolve_config("paper").model_dump(mode="json"))
    # The export carries the profile and an import maps with it again.
    export = c.get(f"/api/sessions/{sid}/export").text
    imported = c.post("/api/sessions/import", files={"file": ("s.jsonl", export.encode())}).json()
    assert imported["profile"] == "robust"


def test_a_database_from_before_profiles_reads_paper(tmp_path: Path) -> None:
    old_sessions_db(tmp_path / "semmap.db", OLD_SESSION_COLUMNS, ("s1", "old", 1.0, 3, 0, 1))
    store = Store(tmp_path / "semmap.db", tmp_path / "blobs")
    try:
        row = store.session("s1")
        assert row is not None and (row.particles, row.profile) == (3, "paper")
    finally:
        store.close()

