"""Log uploads as jobs (progress, SSE, cancel, bad input) and the token rules (bearer, cookie, tickets)."""

from __future__ import annotations

import io
import json
import tarfile
import time

import httpx
from service_helpers import TOKEN, sse_events, wait_for_job


def test_log_job_progress_over_sse_with_ticket(server, tour_archive) -> None:
    c = server.client()
    sid = c.post("/api/sessions", json={"particles": 2}).json()["id"]
    with tour_archive.open("rb") as fh:
        r = c.post(f"/api/sessions/{sid}/log", files={"file": (tour_archive.name, fh)})
    assert r.status_code == 202
    body = r.json()
    # The SSE URL works with no header and no cookie: the ticket is the credential.
    events = sse_events(server, body["events_url"])
    assert events[-1] == ("end", {"state": "done"})
    progress = [d["progress"] for k, d in events if k == "progress"]
    assert progress == sorted(progress) and progress[-1] == 1.0
    job = c.get(f"/api/jobs/{body['job']}").json()
    assert (job["state"], job["session"], job["error"]) == ("done", sid, None)
    assert c.get(f"/api/jobs/{body['job']}/result").json()["schema"] == "semmap.semantic-map/1"
    # Without the ticket, or with a ticket of another job, the stream is refused.
    bare = httpx.get(f"{server.base}/api/jobs/{body['job']}/events")
    assert bare.status_code == 401 and bare.json() == {"detail": "ticket: missing (or send the bearer token)"}
    other = c.post("/api/tickets", json={"scope": "job:someotherjob"}).json()["ticket"]
    wrong = httpx.get(f"{server.base}/api/jobs/{body['job']}/events", params={"ticket": other})
    assert wrong.status_code == 401 and wrong.json() == {"detail": "ticket: not valid for this URL"}


def _one_member_log_job(client: httpx.Client, sid: str, name: str, member: str, data: bytes) -> dict:
    """Upload a gzipped tar holding ``data`` as ``member`` to session ``sid`` as log ``name``; the job's final row."""
    archive = io.BytesIO()
    with tarfile.open(fileobj=archive, mode="w:gz") as tar:
        info = tarfile.TarInfo(member)
        info.size = len(data)
        tar.addfile(info, io.BytesIO(data))
    job = client.post(f"/api/sessions/{sid}/log", files={"file": (name, archive.getvalue())}).json()["job"]
    return wait_for_job(client, job)


def test_bad_logs_fail_with_a_message_naming_the_file(server, tmp_path) -> None:
    c = server.client()
    sid = c.post("/api/sessions", json={}).json()["id"]
    r = c.post(f"/api/sessions/{sid}/log", files={"file": ("notes.docx", b"hello")})
    assert r.status_code == 422 and r.json()["detail"].startswith("file: 'notes.docx' is not a known log kind")
    # An archive whose member escapes its folder is rejected by the safe extraction.
    row = _one_member_log_job(c, sid, "evil.tar.gz", "../escape/tour.jsonl",
                              b'{"t": 0, "type": "odometry", "x": 0, "y": 0, "theta": 0}\n')
    job = row["id"]
    assert row["state"] == "failed"
    assert "evil.tar.gz" in row["error"] and "../escape/tour.jsonl" in row["error"]
    assert str(server.data) not in row["error"]
    assert c.get(f"/api/jobs/{job}/result").status_code == 409
    # A bad line inside a tour names the member file and the line.
    row = _one_member_log_job(c, sid, "bad.tar.gz", "tour/tour.jsonl", b'{"t": 0, "type": "odometry", "x": 0, "y": 0}\n')
    assert row["state"] == "failed" and row["error"].endswith("tour/tour.jsonl:1: theta: missing"), row


def test_cancel_a_running_log_job(start_server, tour_archive) -> None:
    server = start_server(env={"SEMMAP_LOG_BATCH_PAUSE_SECONDS": "0.2"})
    c = server.client()
    sid = c.post("/api/sessions", json={"particles": 2}).json()["id"]
    with tour_archive.open("rb") as fh:
        job = c.post(f"/api/sessions/{sid}/log", files={"file": (tour_archive.name, fh)}).json()["job"]
    time.sleep(0.3)
    assert c.delete(f"/api/jobs/{job}").status_code == 200
    for _ in range(100):
        row = c.get(f"/api/jobs/{job}").json()
        if row["state"] == "cancelled":
            break
        time.sleep(0.05)
    assert row["state"] == "cancelled" and row["progress"] < 1.0
    assert c.get("/api/jobs/nope").json() == {"detail": "job_id: no job 'nope'"}


def test_token_rules(server) -> None:
    anon = server.client(auth=False)
    assert anon.get("/api/health").json()["status"] == "ok"
    assert anon.get("/openapi.json").status_code == 200
    assert anon.get("/").status_code == 200
    r = anon.get("/api/sessions")
    assert r.status_code == 401 and r.json()["detail"].startswith("Authorization: missing")
    wrong = anon.get("/api/sessions", headers={"Authorization": "Bearer nope"})
    assert wrong.json() == {"detail": "Authorization: wrong token"}
    assert anon.post("/api/login", json={"token": "nope"}).json() == {"detail": "token: wrong token"}
    login = anon.post("/api/login", json={"token": TOKEN})
    assert login.status_code == 204 and "httponly" in login.headers["set-cookie"].lower()
    assert anon.get("/api/sessions").status_code == 200  # the cookie now rides along
    # The OpenAPI document states the one error shape, validation errors included.
    spec = anon.get("/openapi.json").json()
    post = spec["paths"]["/api/sessions/{session_id}/events"]["post"]
    assert post["responses"]["422"]["content"]["application/json"]["schema"] == {"$ref": "#/components/schemas/ErrorDetail"}
    assert "HTTPValidationError" not in spec["components"]["schemas"]
    assert anon.get("/static/../server/auth.py").status_code == 404


def test_generated_token_is_stored_and_printed_once(start_server, tmp_path) -> None:
    data = tmp_path / "gen"
    s = start_server(data, env={"SEMMAP_TOKEN": ""})
    token = (data / "token").read_text().strip()
    assert len(token) >= 32 and (data / "token").stat().st_mode & 0o777 == 0o600
    assert httpx.get(s.base + "/api/sessions", headers={"Authorization": f"Bearer {token}"}).status_code == 200
    s.stop()
    assert s.log_text().count(token) == 1
    again = start_server(data, env={"SEMMAP_TOKEN": ""})
    again.stop()
    assert token not in again.log_text()


def test_a_finished_session_continues_with_a_further_log(server, tour_archive) -> None:
    """The robot comes back another day: the second log is shifted in time and appended to the same session."""
    c = server.client()
    sid = c.post("/api/sessions", json={"particles": 2}).json()["id"]
    jobs = []
    for _ in range(2):
        with tour_archive.open("rb") as fh:
            jobs.append(c.post(f"/api/sessions/{sid}/log", files={"file": (tour_archive.name, fh)}).json()["job"])
        for _ in range(600):
            if c.get(f"/api/jobs/{jobs[-1]}").json()["state"] in ("done", "failed"):
                break
            time.sleep(0.1)
    assert [c.get(f"/api/jobs/{j}").json()["state"] for j in jobs] == ["done", "done"]
    doc = c.get(f"/api/sessions/{sid}/map").json()
    ts = [n["t"] for n in doc["nodes"]]
    assert ts == sorted(ts)
    lines = [json.loads(x) for x in c.get(f"/api/sessions/{sid}/export").text.splitlines()[1:]]
    ends = [i for i, x in enumerate(lines) if x["type"] == "semmap.finish"]
    assert len(ends) == 2 and ends[1] == len(lines) - 1 and ends[1] == 2 * ends[0] + 1
    first, second = lines[: ends[0]], lines[ends[0] + 1 : ends[1]]
    # Same log, shifted to start one second after the first day's last event.
    assert second[0]["t"] == first[-1]["t"] + 1.0
    assert [x["type"] for x in first] == [x["type"] for x in second]
    assert c.get(f"/api/sessions/{sid}").json()["state"] == "finished"


def test_images_in_an_uploaded_tour_become_blobs(server, tour_records, tmp_path) -> None:
    from PIL import Image

    folder = tmp_path / "tour"
    (folder / "images").mkdir(parents=True)
    Image.new("RGB", (8, 6), (200, 10, 10)).save(folder / "images" / "f0.png")
    records = [*tour_records[:20], {"t": tour_records[19]["t"], "type": "image", "file": "images/f0.png"}]
    (folder / "tour.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    archive = tmp_path / "with_images.tar.gz"
    with tarfile.open(archive, "w:gz") as tar:
        tar.add(folder, arcname="tour")
    c = server.client()
    sid = c.post("/api/sessions", json={"particles": 2}).json()["id"]
    job = c.post(f"/api/sessions/{sid}/log", files={"file": (archive.name, archive.read_bytes())}).json()["job"]
    for _ in range(300):
        row = c.get(f"/api/jobs/{job}").json()
        if row["state"] in ("done", "failed"):
            break
        time.sleep(0.1)
    assert row["state"] == "done", row
    image = [json.loads(x) for x in c.get(f"/api/sessions/{sid}/export").text.splitlines() if '"image"' in x][0]
    import hashlib

    digest = hashlib.sha256((folder / "images" / "f0.png").read_bytes()).hexdigest()
    assert image["file"] == f"{digest}.png" and (server.data / "blobs" / image["file"]).is_file()
