"""A node's arrival to the scene update a connected viewer client receives: the live viewer's update latency.

    .venv/bin/python -m benchmarks.service.viewer_latency [--runs 3] [--seconds 60] [--particles 5]

Per run: a ``semmap serve`` child on a free 127.0.0.1 port (the viewer host as configured: its own network
namespace where the machine allows), one session, its viewer, and one websocket client through the ticketed proxy
(viser's subprotocol and the ticket cookie, as a browser). A simulated tour is posted in real time, one scan and
its odometry per 200 ms tick. Which tick makes which node is known in advance (node creation depends on odometry
and spacing only: a one-particle mapper fed the same ticks says so). The client decodes every viser message
(zstd msgpack, ``binaryBufferLengths``) and notes when a ``/nodes`` point cloud (made, or its points updated in place) with k or more points arrives;
node k's latency is that moment minus the moment the POST carrying its scan was sent. So it covers the POST,
storing, the mapper's step, the scene query, the pipe to the viewer host, the redraw and the websocket relay.
Reported per run and over all runs: median and p90 (goal: median <= 200 ms), and the nodes that never showed.
Writes benchmarks/results/viewer_latency.{json,md}.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
import msgspec
import numpy as np
import viser
import websockets
import zstandard

from benchmarks.provenance import write_results
from benchmarks.service.viewer_load import OUT, TOKEN, ServerProcess, tour_ticks

GOAL_MS = 200.0


def node_counts(ticks: list[list[dict]], particles: int) -> list[int]:
    """The mapper's node count after each tick (one particle suffices: nodes do not depend on the particles)."""
    from mapping.config import SemmapConfig
    from mapping.events import event_from_record
    from mapping.semantic_graph import SemanticGraphMapper

    mapper = SemanticGraphMapper(SemmapConfig().for_run(particles=1, seed=0))
    out = []
    for tick in ticks:
        for record in tick:
            event = event_from_record(record)
            if event is not None:
                mapper.push(event)
        out.append(len(mapper.nodes))
    return out


def nodes_in(frame: bytes, unzstd: Any) -> int | None:
    """The point count of the last ``/nodes`` point cloud in one viser websocket frame (None: there is none)."""
    inner_len = int.from_bytes(frame[:8], "little")
    comp_len = int.from_bytes(frame[8:16], "little")
    payload = msgspec.msgpack.decode(unzstd.decompress(frame[16 : 16 + comp_len], max_output_size=inner_len))
    lengths = payload.get("binaryBufferLengths", ())
    found = None
    for msg in payload.get("messages", ()):
        if msg.get("name") != "/nodes":
            continue
        # Made (``PointCloudMessage``) or, after the first redraw, updated in place (``SceneNodeUpdateMessage``).
        props = msg.get("props") if msg.get("type") == "PointCloudMessage" else msg.get("updates")
        points = (props or {}).get("points") if msg.get("type") in ("PointCloudMessage", "SceneNodeUpdateMessage") else None
        if isinstance(points, dict) and "__binary_index" in points:
            found = int(lengths[points["__binary_index"]] // 12)  # float32 x, y, z
    return found


async def one_run(server: ServerProcess, ticks: list[list[dict]], counts: list[int], particles: int) -> dict:
    async with httpx.AsyncClient(base_url=server.base, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=120) as c:
        sid = (await c.post("/api/sessions", json={"particles": particles, "seed": 0})).json()["id"]
        v = (await c.get(f"/api/sessions/{sid}/viewer")).json()
        ticket = v["url"].split("ticket=", 1)[1]
        seen: dict[int, float] = {}  # node count -> when the client first received a /nodes cloud that large
        stop = asyncio.Event()
        ready = asyncio.Event()

        async def client() -> None:
            unzstd = zstandard.ZstdDecompressor()
            url = f"ws://127.0.0.1:{server.port}/viewer/{sid}"
            async with websockets.connect(url, subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
                                          additional_headers={"Cookie": f"semmap_viewer={ticket}"}, max_size=None,
                                          open_timeout=60) as ws:  # fmt: skip
                await ws.send(msgspec.msgpack.encode(CAMERA))  # viser counts a client at its first camera message
                ready.set()
                while not stop.is_set():
                    try:
                        frame = await asyncio.wait_for(ws.recv(), timeout=0.5)
                    except TimeoutError:
                        continue
                    now = time.perf_counter()
                    n = nodes_in(frame, unzstd) if isinstance(frame, bytes) else None
                    if n is not None and n not in seen:
                        seen[n] = now

        task = asyncio.create_task(client())
        await asyncio.wait_for(ready.wait(), 120)
        await asyncio.sleep(1.0)
        sent: dict[int, float] = {}  # node -> when the POST carrying its scan was sent
        seq, made = 0, 0
        t_start = time.perf_counter()
        for i, tick in enumerate(ticks):
            t = time.perf_counter()
            for k in range(made + 1, counts[i] + 1):
                sent[k] = t
            made = counts[i]
            r = await c.post(f"/api/sessions/{sid}/events", json={"seq": seq, "events": tick})
            seq = r.json()["next_seq"]
            await asyncio.sleep(max(0.0, t_start + 0.2 * (i + 1) - time.perf_counter()))
        deadline = time.perf_counter() + 60
        while max(seen, default=0) < made and time.perf_counter() < deadline:
            await asyncio.sleep(0.1)
        stop.set()
        await task
        stats = (await c.get(f"/api/sessions/{sid}/viewer")).json()
    shown = sorted(seen)
    lat = []
    for k, t in sent.items():
        first = next((seen[n] for n in shown if n >= k), None)  # a redraw can cover several nodes at once
        if first is not None:
            lat.append(1000 * (first - t))
    return {"nodes": made, "measured": len(lat), "missing": made - len(lat),
            "median_ms": round(float(np.median(lat)), 1) if lat else None,
            "p90_ms": round(float(np.percentile(lat, 90)), 1) if lat else None,
            # The server's own part: burst applied -> redraw queued, record stored -> redraw queued (per redraw).
            "redraw_lag_ms_p50": stats["lag_ms_p50"], "stored_to_redraw_ms_p50": stats["ingest_lag_ms_p50"],
            "latencies_ms": [round(x, 1) for x in lat]}  # fmt: skip


CAMERA = {
    "type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [0.0, 0.0, 20.0], "fov": 1.0,
    "near": 0.01, "far": 1000.0, "image_height": 480, "image_width": 640, "look_at": [0.0, 0.0, 0.0],
    "up_direction": [0.0, 0.0, 1.0],
}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--particles", type=int, default=5)
    args = ap.parse_args()
    ticks = tour_ticks(args.seconds)
    counts = node_counts(ticks, args.particles)
    runs = []
    for _ in range(args.runs):
        with tempfile.TemporaryDirectory() as d:
            server = ServerProcess(Path(d) / "data")
            try:
                runs.append(asyncio.run(one_run(server, ticks, counts, args.particles)))
            finally:
                server.stop()
    every = [x for r in runs for x in r["latencies_ms"]]
    medians = [r["median_ms"] for r in runs if r["median_ms"] is not None]
    summary = {
        "median_of_run_medians_ms": round(float(np.median(medians)), 1) if medians else None,
        "median_ms": round(float(np.median(every)), 1) if every else None,
        "p90_ms": round(float(np.percentile(every, 90)), 1) if every else None,
        "goal_median_ms": GOAL_MS,
    }
    OUT.mkdir(parents=True, exist_ok=True)
    write_results(OUT / "viewer_latency.json", {"seconds": args.seconds, "ticks": len(ticks), "particles": args.particles,
                                                "cpus": os.cpu_count(), "summary": summary, "runs": runs}, indent=2)  # fmt: skip
    md = [f"# Viewer update latency: node's POST sent -> its /nodes update received by a viewer client "
          f"({len(ticks)} ticks at 5 Hz, {args.particles} particles, {os.cpu_count()} cores)", "",
          "| run | nodes | measured | median (ms) | p90 (ms) | server: applied->redraw p50 (ms) | stored->redraw p50 (ms) |",
          "|---|---|---|---|---|---|---|"]  # fmt: skip
    for i, r in enumerate(runs):
        md.append(f"| {i + 1} | {r['nodes']} | {r['measured']} | {r['median_ms']} | {r['p90_ms']} | "
                  f"{r['redraw_lag_ms_p50']} | {r['stored_to_redraw_ms_p50']} |")  # fmt: skip
    md.append(f"| all | {sum(r['nodes'] for r in runs)} | {len(every)} | {summary['median_ms']} | {summary['p90_ms']} | | |")
    md += ["", f"Median of the run medians: {summary['median_of_run_medians_ms']} ms (goal <= {GOAL_MS:.0f} ms)."]
    write_results(OUT / "viewer_latency.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
