"""Load on the service: N concurrent sessions each posting a scan (with its odometry) 5 times a second.

Run: ``.venv/bin/python -m benchmarks.service.load [--sessions 20 --seconds 60 --particles 10]``
(writes ``benchmarks/results/service_load.json`` and ``.md``). Loopback only and bounded: a
``semmap serve`` child process on a free 127.0.0.1 port, stopped at the end. Each session
replays its own simulated tour in real time (one scan and the odometry before it per 200 ms
tick, pre-encoded raw HTTP/1.1 on one keep-alive connection per session), with its viewer started so every applied burst is redrawn. Reported: ingest latency
(POST /events until the durable acknowledgement) p50/p99 over all posts, the viewer's lag
(burst applied → redraw queued, and record stored → redraw queued), and how far the mappers
fell behind (records stored but not yet applied) at the end.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

from benchmarks.provenance import write_results
from benchmarks.service.common import TOKEN, free_port, tour_ticks

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "benchmarks" / "results"


def _requests(port: int, sid: str, ticks: list[list[dict]]) -> list[bytes]:
    """Every POST of a session as raw HTTP/1.1 bytes, encoded up front: the client must stay cheap, since
    it shares the two cores with the server (httpx alone took most of a core at 100 posts/s)."""
    out, seq = [], 0
    for batch in ticks:
        body = json.dumps({"seq": seq, "events": batch}, separators=(",", ":")).encode()
        head = (f"POST /api/sessions/{sid}/events HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                f"Authorization: Bearer {TOKEN}\r\nContent-Type: application/json\r\n"
                f"Content-Length: {len(body)}\r\n\r\n").encode()  # fmt: skip
        out.append(head + body)
        seq += len(batch)
    return out


async def _read_response(reader: asyncio.StreamReader) -> tuple[int, bytes]:
    head = await reader.readuntil(b"\r\n\r\n")
    status = int(head.split(b" ", 2)[1])
    length = next(int(v) for k, _, v in (ln.partition(b":") for ln in head.split(b"\r\n")) if k.lower() == b"content-length")
    return status, await reader.readexactly(length)


async def _session(
    client: httpx.AsyncClient, port: int, ticks: list[list[dict]], particles: int, t0: float, viewer: bool
) -> dict:
    sid = (await client.post("/api/sessions", json={"particles": particles, "seed": 0})).json()["id"]
    if viewer:
        await client.get(f"/api/sessions/{sid}/viewer")
    requests = _requests(port, sid, ticks)
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    lat: list[float] = []
    for k, raw in enumerate(requests):
        # A fixed 5 Hz schedule from a common start; a late post is sent at once, never skipped.
        await asyncio.sleep(max(0.0, t0 + 0.2 * k - time.perf_counter()))
        start = time.perf_counter()
        writer.write(raw)
        status, body = await _read_response(reader)
        lat.append(time.perf_counter() - start)
        if status != 200:
            raise RuntimeError(f"POST answered {status}: {body[:200]!r}")
    writer.close()
    return {"id": sid, "latencies": lat, "events": json.loads(body)["next_seq"]}


async def _idle(client: httpx.AsyncClient, ticks: list[list[dict]]) -> list[float]:
    """One session alone, posts back to back: the latency floor of the stack on this machine."""
    sid = (await client.post("/api/sessions", json={"particles": 1, "seed": 0})).json()["id"]
    lat, seq = [], 0
    for batch in ticks[:100]:
        start = time.perf_counter()
        r = await client.post(f"/api/sessions/{sid}/events", json={"seq": seq, "events": batch})
        lat.append(time.perf_counter() - start)
        seq = r.json()["next_seq"]
    await client.delete(f"/api/sessions/{sid}")
    return lat


async def _run(base: str, sessions: int, seconds: float, particles: int, viewer: bool) -> dict:
    # Four simulated tours shared round-robin (each session maps its copy on its own); sessions post at
    # evenly spread phases of the 200 ms period, as independent robots would.
    tours = [tour_ticks(i)[: int(seconds * 5)] for i in range(min(4, sessions))]
    ticks = [tours[i % len(tours)] for i in range(sessions)]
    port = int(base.rsplit(":", 1)[1])
    limits = httpx.Limits(max_connections=sessions + 4)
    async with httpx.AsyncClient(base_url=base, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=60, limits=limits) as c:
        idle = np.asarray(await _idle(c, ticks[0])) * 1000.0
        t0 = time.perf_counter() + 3.0  # time for every session to be created first
        results = await asyncio.gather(*(_session(c, port, t, particles, t0 + 0.2 * i / sessions, viewer) for i, t in enumerate(ticks)))
        wall = time.perf_counter() - t0
        behind = []
        for r in results:
            info = (await c.get(f"/api/sessions/{r['id']}")).json()
            behind.append(info["events"] - info["applied"])
            r["nodes_at_end_of_posting"] = info["nodes"]
        viewers = [(await c.get(f"/api/sessions/{r['id']}/viewer")).json() for r in results] if viewer else []
        catch_up = time.perf_counter()
        for r in results:
            while (info := (await c.get(f"/api/sessions/{r['id']}")).json())["applied"] < info["events"]:
                await asyncio.sleep(0.1)
        catch_up = time.perf_counter() - catch_up
    lat = np.concatenate([r["latencies"] for r in results]) * 1000.0
    pct = lambda key, q: float(np.nanmax([v[key] for v in viewers if v[key] is not None] or [np.nan]))  # noqa: E731
    return {
        "sessions": sessions, "seconds": seconds, "viewers": viewer, "particles": particles, "posts": int(lat.size),
        "scans_per_second_offered": round(sessions * 5.0, 1), "wall_s": round(wall, 2),
        "idle_ingest_ms": {"p50": round(float(np.percentile(idle, 50)), 2), "p99": round(float(np.percentile(idle, 99)), 2)},
        "ingest_ms": {"p50": round(float(np.percentile(lat, 50)), 2), "p99": round(float(np.percentile(lat, 99)), 2),
                      "max": round(float(lat.max()), 2)},
        "viewer_lag_ms_worst_session": {"applied_to_redraw_p50": pct("lag_ms_p50", 50),
                                        "applied_to_redraw_p99": pct("lag_ms_p99", 99),
                                        "stored_to_redraw_p50": pct("ingest_lag_ms_p50", 50),
                                        "stored_to_redraw_p99": pct("ingest_lag_ms_p99", 99)},
        "viewer_updates": int(sum(v["updates"] for v in viewers)),
        "records_not_yet_applied_at_end": {"max": int(max(behind)), "mean": round(float(np.mean(behind)), 1)},
        "catch_up_s": round(catch_up, 2),
        "nodes_per_session": [r["nodes_at_end_of_posting"] for r in results],
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--name", default="service_load")
    ap.add_argument("--no-viewer", action="store_true", help="do not start the sessions' viewers")
    args = ap.parse_args()
    assert args.seconds <= 300 and args.sessions <= 50, "bounded benchmark"
    port = free_port()
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="semmap-load-") as tmp:
        env = {**os.environ, "SEMMAP_TOKEN": TOKEN}
        log = open(Path(tmp) / "server.log", "w")  # noqa: SIM115
        proc = subprocess.Popen(
            [sys.executable, "-m", "mapping.cli", "serve", "--host", "127.0.0.1", "--port", str(port), "--data", tmp],
            cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
        )  # fmt: skip
        base = f"http://127.0.0.1:{port}"
        try:
            for _ in range(600):
                try:
                    if httpx.get(base + "/api/health", timeout=1).status_code == 200:
                        break
                except httpx.HTTPError:
                    time.sleep(0.1)
            result = asyncio.run(_run(base, args.sessions, args.seconds, args.particles, not args.no_viewer))
        finally:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=60)
            log.close()
    # The machine is shared: other work running at the same time shows in the load average.
    result["machine"] = {"cpus": os.cpu_count(), "loadavg_before": [round(x, 2) for x in load_before],
                         "loadavg_after": [round(x, 2) for x in os.getloadavg()], "python": platform.python_version(), "sqlite_synchronous": "NORMAL (durability=process)"}
    OUT.mkdir(parents=True, exist_ok=True)
    write_results(OUT / f"{args.name}.json", result, indent=2)
    i, v = result["ingest_ms"], result["viewer_lag_ms_worst_session"]
    md = (
        f"# Service load ({args.sessions} sessions x 5 scans/s x {args.seconds:g} s, {args.particles} particles)\n\n"
        f"Machine load average before the run (1/5/15 min): {result['machine']['loadavg_before']} on "
        f"{result['machine']['cpus']} cores (shared machine).\n\n"
        f"| metric | value |\n| --- | --- |\n| posts | {result['posts']} |\n"
        f"| one idle session, back-to-back posts: ingest p50 / p99 (ms) | {result['idle_ingest_ms']['p50']} / "
        f"{result['idle_ingest_ms']['p99']} |\n"
        f"| ingest p50 / p99 / max (ms) | {i['p50']} / {i['p99']} / {i['max']} |\n"
        f"| viewer lag, applied → redraw, worst session p50 / p99 (ms) | {v['applied_to_redraw_p50']} / {v['applied_to_redraw_p99']} |\n"
        f"| viewer lag, stored → redraw, worst session p50 / p99 (ms) | {v['stored_to_redraw_p50']} / {v['stored_to_redraw_p99']} |\n"
        f"| records not yet applied when posting ended (max / mean) | {result['records_not_yet_applied_at_end']['max']} / "
        f"{result['records_not_yet_applied_at_end']['mean']} |\n| catch-up after posting (s) | {result['catch_up_s']} |\n"
    )  # fmt: skip
    write_results(OUT / f"{args.name}.md", md)
    print(md)


if __name__ == "__main__":
    main()
