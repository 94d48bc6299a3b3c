"""100 viewer connections on one live session: the server's update lag and memory while they hold the stream.

    .venv/bin/python -m benchmarks.service.viewer_load [--clients 100] [--seconds 40]

A ``semmap serve`` child on a free 127.0.0.1 port; one session replays a simulated tour in real time (one
scan and its odometry per 200 ms tick). Plain websocket clients (real browsers would not fit this machine)
open ``/viewer/{id}`` through the ticketed proxy with viser's subprotocol and the ticket cookie -- the
handshake is the viewer's hello; viser then pushes the scene and every redraw -- and count what they receive.
Run once with 0 and once with ``--clients`` viewers so the cost of the connections shows. Reported: the
server's redraw lag (``GET /api/sessions/{id}/viewer``: burst applied -> redraw queued, record stored ->
redraw queued), POST latency, messages per client, and the RSS of the server and its children (psutil).
Writes benchmarks/results/viewer_load.{json,md}.
"""

from __future__ import annotations

import argparse
import importlib.util
import asyncio
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
import psutil
import viser
import websockets

from benchmarks.provenance import write_results

ROOT = Path(__file__).resolve().parents[2]


def _service_helpers():  # type: ignore[no-untyped-def]
    """The service tests' loopback server starter (``tests/server/service_helpers.py``), loaded from its file: the
    tests folder is not a package, and the benchmarks edit no ``sys.path``."""
    spec = importlib.util.spec_from_file_location("service_helpers", ROOT / "tests" / "server" / "service_helpers.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_helpers = _service_helpers()
TOKEN, ServerProcess = _helpers.TOKEN, _helpers.ServerProcess

OUT = ROOT / "benchmarks" / "results"


def tour_ticks(seconds: float) -> list[list[dict]]:
    from mapping.config import SimulationConfig
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.simulator import simulate_tour

    tour = simulate_tour(generated_floor(seed=3), config=SimulationConfig(tour_rooms=3), rng=np.random.default_rng(3))
    with tempfile.TemporaryDirectory() as d:
        tour.write(Path(d) / "t")
        recs = [json.loads(x) for x in (Path(d) / "t" / "tour.jsonl").read_text().splitlines() if x.strip()]
    ticks: list[list[dict]] = [[]]
    for r in recs:
        ticks[-1].append(r)
        if r["type"] == "scan":
            ticks.append([])
    return ticks[: int(seconds * 5)]


def rss_gib(pid: int) -> float:
    p = psutil.Process(pid)
    total = p.memory_info().rss + sum(c.memory_info().rss for c in p.children(recursive=True))
    return round(total / 2**30, 3)


async def viewer_client(port: int, sid: str, ticket: str, stop: asyncio.Event, stats: dict) -> None:
    url = f"ws://127.0.0.1:{port}/viewer/{sid}"
    t0 = time.perf_counter()
    async with websockets.connect(url, subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
                                  additional_headers={"Cookie": f"semmap_viewer={ticket}"}, max_size=None,
                                  open_timeout=60) as ws:  # fmt: skip
        first = True
        while not stop.is_set():
            try:
                msg = await asyncio.wait_for(ws.recv(), timeout=0.5)
            except TimeoutError:
                continue
            if first:
                stats["first_ms"].append(1000 * (time.perf_counter() - t0))
                first = False
            stats["messages"] += 1
            stats["bytes"] += len(msg)


async def run(server: ServerProcess, clients: int, ticks: list[list[dict]]) -> dict:
    async with httpx.AsyncClient(base_url=server.base, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=60) as c:
        sid = (await c.post("/api/sessions", json={"particles": 5, "seed": 0})).json()["id"]
        v = (await c.get(f"/api/sessions/{sid}/viewer")).json()
        ticket = v["url"].split("ticket=", 1)[1]
        stop = asyncio.Event()
        stats: dict = {"first_ms": [], "messages": 0, "bytes": 0}
        tasks = [asyncio.create_task(viewer_client(server.port, sid, ticket, stop, stats)) for _ in range(clients)]
        while len(stats["first_ms"]) < clients and not any(t.done() for t in tasks):
            await asyncio.sleep(0.1)
        rss_before = rss_gib(server.proc.pid)
        post_ms: list[float] = []
        seq = 0
        t_start = time.perf_counter()
        for i, tick in enumerate(ticks):
            t = time.perf_counter()
            r = await c.post(f"/api/sessions/{sid}/events", json={"seq": seq, "events": tick})
            post_ms.append(1000 * (time.perf_counter() - t))
            seq = r.json()["next_seq"]
            await asyncio.sleep(max(0.0, t_start + 0.2 * (i + 1) - time.perf_counter()))
        await asyncio.sleep(2.0)
        rss_after = rss_gib(server.proc.pid)
        v = (await c.get(f"/api/sessions/{sid}/viewer")).json()
        stop.set()
        errors = [repr(t.exception()) for t in await asyncio.gather(*tasks, return_exceptions=True) if t is not None]
    return {
        "clients": clients, "connected": len(stats["first_ms"]), "client_errors": errors[:3],
        "first_message_ms_p50": round(float(np.percentile(stats["first_ms"], 50)), 1) if stats["first_ms"] else None,
        "messages_per_client": round(stats["messages"] / max(clients, 1), 1),
        "mb_sent_total": round(stats["bytes"] / 2**20, 1),
        "post_ms_p50": round(float(np.percentile(post_ms, 50)), 1), "post_ms_p99": round(float(np.percentile(post_ms, 99)), 1),
        "updates": v["updates"], "lag_ms_p50": v["lag_ms_p50"], "lag_ms_p99": v["lag_ms_p99"],
        "ingest_lag_ms_p50": v["ingest_lag_ms_p50"], "ingest_lag_ms_p99": v["ingest_lag_ms_p99"],
        "server_rss_gib_before": rss_before, "server_rss_gib_after": rss_after,
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--clients", type=int, default=100)
    ap.add_argument("--seconds", type=float, default=40.0)
    args = ap.parse_args()
    ticks = tour_ticks(args.seconds)
    rows = []
    for n in (0, args.clients):
        with tempfile.TemporaryDirectory() as d:
            server = ServerProcess(Path(d) / "data")
            try:
                rows.append(asyncio.run(run(server, n, ticks)))
            finally:
                server.stop()
    OUT.mkdir(parents=True, exist_ok=True)
    write_results(OUT / "viewer_load.json", {"seconds": args.seconds, "ticks": len(ticks), "cpus": os.cpu_count(),
                                             "runs": rows}, indent=2)  # fmt: skip
    md = [f"# {args.clients} viewer websockets on one live session ({len(ticks)} ticks at 5 Hz, {os.cpu_count()} cores)", "",
          "| viewers | connected | first msg p50 (ms) | msgs/client | redraw lag p50/p99 (ms) | stored->redraw p50/p99 (ms) "
          "| POST p50/p99 (ms) | server+children RSS before/after (GiB) |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        md.append(f"| {r['clients']} | {r['connected']} | {r['first_message_ms_p50']} | {r['messages_per_client']} | "
                  f"{r['lag_ms_p50']}/{r['lag_ms_p99']} | {r['ingest_lag_ms_p50']}/{r['ingest_lag_ms_p99']} | "
                  f"{r['post_ms_p50']}/{r['post_ms_p99']} | {r['server_rss_gib_before']}/{r['server_rss_gib_after']} |")  # fmt: skip
    write_results(OUT / "viewer_load.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
