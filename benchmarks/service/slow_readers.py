"""Slow readers on one session must not slow the rest of the service (issue 16, finding 3).

Run: ``.venv/bin/python -m benchmarks.service.slow_readers [--readers 40 --seconds 60]`` (writes
``benchmarks/results/service_slow_readers.json`` and ``.md``; ``--code DIR`` runs the server of another checkout,
e.g. the commit before a change, ``--name`` names the result files). Loopback only and bounded: a ``semmap serve``
child process on a free 127.0.0.1 port, stopped at the end.

The load: session *busy* (``--busy-particles``, 200) gets the first ``--backlog`` scans of a simulated 3-room tour
at once, so its mapper is far behind, then one scan (with its odometry) every 200 ms; ``--readers`` clients read
its map in a loop, ``--pause`` (1 s) after each answer (a read waits for the mapper to apply every record
acknowledged before it, so while the backlog lasts these reads are slow). Session
*other* (10 particles) ingests its own tour at 5 scans/s and reads its current region once a second, and
``/api/health`` is polled 5 times a second. Reported per stream: latency p50/p99/max (ms) and how many requests
did not answer within ``--timeout`` s (counted at the timeout in the percentiles), plus the readers' answers
(200, 503, timeouts).
"""

from __future__ import annotations

import argparse
import asyncio
import datetime
import json
import os
import platform
import shlex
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


class Stream:
    """Latencies of one kind of request; a request past the timeout counts at the timeout."""

    def __init__(self, timeout: float) -> None:
        self.timeout = timeout
        self.ms: list[float] = []
        self.timeouts = 0
        self.status: dict[str, int] = {}

    async def timed(self, request):  # type: ignore[no-untyped-def]
        start = time.perf_counter()
        try:
            r = await asyncio.wait_for(request, self.timeout)
        except (TimeoutError, httpx.TimeoutException):
            self.timeouts += 1
            self.ms.append(self.timeout * 1000.0)
            self.status["timeout"] = self.status.get("timeout", 0) + 1
            return None
        self.ms.append((time.perf_counter() - start) * 1000.0)
        self.status[str(r.status_code)] = self.status.get(str(r.status_code), 0) + 1
        return r

    def summary(self) -> dict:
        a = np.asarray(self.ms) if self.ms else np.asarray([np.nan])
        return {"requests": len(self.ms), "p50_ms": round(float(np.percentile(a, 50)), 2),
                "p99_ms": round(float(np.percentile(a, 99)), 2), "max_ms": round(float(a.max()), 2),
                "timeouts": self.timeouts, "status": self.status}  # fmt: skip


async def _ingest(c: httpx.AsyncClient, sid: str, ticks: list[list[dict]], seq: int, end: float, s: Stream) -> int:
    k = 0
    t0 = time.perf_counter()
    while time.perf_counter() < end and k < len(ticks):
        await asyncio.sleep(max(0.0, t0 + 0.2 * k - time.perf_counter()))
        r = await s.timed(c.post(f"/api/sessions/{sid}/events", json={"seq": seq, "events": ticks[k]}))
        if r is not None and r.status_code == 200:
            seq = r.json()["next_seq"]
        k += 1
    return seq


async def _poll(c: httpx.AsyncClient, path: str, period: float, end: float, s: Stream) -> None:
    t0 = time.perf_counter()
    k = 0
    while time.perf_counter() < end:
        await asyncio.sleep(max(0.0, t0 + period * k - time.perf_counter()))
        await s.timed(c.get(path))
        k += 1


async def _reader(c: httpx.AsyncClient, path: str, end: float, pause: float, s: Stream) -> None:
    """Read, then read again ``pause`` s after the answer (Retry-After after a 503), like a page polling."""
    while time.perf_counter() < end:
        r = await s.timed(c.get(path))
        wait = float(r.headers.get("retry-after", "1")) if r is not None and r.status_code == 503 else pause
        await asyncio.sleep(min(wait, max(0.0, end - time.perf_counter())))


async def _run(base: str, args: argparse.Namespace) -> dict:
    busy_ticks, other_ticks = tour_ticks(0), tour_ticks(1)
    limits = httpx.Limits(max_connections=args.readers + 20, max_keepalive_connections=args.readers + 20)
    headers = {"Authorization": f"Bearer {TOKEN}"}
    timeout = httpx.Timeout(args.timeout + 5)
    async with httpx.AsyncClient(base_url=base, headers=headers, timeout=timeout, limits=limits) as c:
        busy = (await c.post("/api/sessions", json={"particles": args.busy_particles, "seed": 0})).json()["id"]
        other = (await c.post("/api/sessions", json={"particles": 10, "seed": 0})).json()["id"]
        backlog = [r for t in busy_ticks[: args.backlog] for r in t]
        r = await c.post(f"/api/sessions/{busy}/events", json={"seq": 0, "events": backlog})
        busy_seq = r.json()["next_seq"]
        await c.post(f"/api/sessions/{other}/events", json={"seq": 0, "events": other_ticks[0]})
        await c.get(f"/api/sessions/{other}/region")  # loaded and caught up before the clock starts
        streams = {name: Stream(args.timeout) for name in ("health", "other_ingest", "other_region", "busy_ingest", "busy_map_reads")}
        end = time.perf_counter() + args.seconds
        await asyncio.gather(
            _ingest(c, busy, busy_ticks[args.backlog :], busy_seq, end, streams["busy_ingest"]),
            _ingest(c, other, other_ticks[1:], len(other_ticks[0]), end, streams["other_ingest"]),
            _poll(c, "/api/health", 0.2, end, streams["health"]),
            _poll(c, f"/api/sessions/{other}/region", 1.0, end, streams["other_region"]),
            *(_reader(c, f"/api/sessions/{busy}/map", end, args.pause, streams["busy_map_reads"]) for _ in range(args.readers)),
        )  # fmt: skip
        try:
            info = (await c.get(f"/api/sessions/{busy}", timeout=args.timeout)).json()
            behind = info["events"] - info["applied"]
        except httpx.HTTPError:
            behind = None
    return {"streams": {k: v.summary() for k, v in streams.items()}, "busy_records_not_yet_applied_at_end": behind}


def _commit(code: Path) -> str:
    try:
        out = subprocess.run(["git", "-C", str(code), "rev-parse", "HEAD"], capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "-C", str(code), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
        return out.stdout.strip() + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--readers", type=int, default=40)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--busy-particles", type=int, default=200)
    ap.add_argument("--backlog", type=int, default=600, help="scans posted at once to the busy session")
    ap.add_argument("--pause", type=float, default=1.0, help="seconds a reader waits after an answer")
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds a request may take before it counts as lost")
    ap.add_argument("--code", type=Path, default=ROOT, help="checkout whose server runs (default: this one)")
    ap.add_argument("--name", default="service_slow_readers")
    args = ap.parse_args()
    assert args.seconds <= 300 and args.readers <= 100, "bounded benchmark"
    port = free_port()
    load_before = os.getloadavg()
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    with tempfile.TemporaryDirectory(prefix="semmap-slow-") as tmp:
        env = {**os.environ, "SEMMAP_TOKEN": TOKEN}
        log = open(Path(tmp) / "server.log", "w")  # noqa: SIM115
        proc = subprocess.Popen(
            [sys.executable, "-m", "server.cli", "serve", "--host", "127.0.0.1", "--port", str(port), "--data", tmp,
             "--no-viewer"],
            cwd=args.code.resolve(), env=env, stdout=log, stderr=subprocess.STDOUT,
        )  # fmt: skip
        base = f"http://127.0.0.1:{port}"
        try:
            for _ in range(600):
                try:
                    if httpx.get(base + "/api/health", timeout=1).status_code == 200:
                        break
                except httpx.HTTPError:
                    time.sleep(0.1)
            result = asyncio.run(_run(base, args))
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            log.close()
    command = " ".join(["python -m benchmarks.service.slow_readers", *map(shlex.quote, sys.argv[1:])])
    result.update({
        "command": command, "date": started, "server_commit": _commit(args.code),
        "readers": args.readers, "seconds": args.seconds, "busy_particles": args.busy_particles,
        "backlog_scans": args.backlog, "reader_pause_s": args.pause, "timeout_s": args.timeout,
        "machine": {"cpus": os.cpu_count(), "loadavg_before": [round(x, 2) for x in load_before],
                    "loadavg_after": [round(x, 2) for x in os.getloadavg()], "python": platform.python_version()},
    })  # fmt: skip
    OUT.mkdir(parents=True, exist_ok=True)
    write_results(OUT / f"{args.name}.json", result, indent=2)
    rows = "".join(
        f"| {k} | {v['requests']} | {v['p50_ms']} | {v['p99_ms']} | {v['max_ms']} | {v['timeouts']} | "
        f"{', '.join(f'{s}: {n}' for s, n in sorted(v['status'].items()))} |\n"
        for k, v in result["streams"].items()
    )
    md = (
        f"# Slow readers: {args.readers} map readers on a busy session ({args.busy_particles} particles, "
        f"{args.backlog} scans of backlog) for {args.seconds:g} s\n\n"
        f"Command: `{result['command']}`  \nServer commit: `{result['server_commit']}`  \nDate: {started}  \n"
        f"Machine: {os.cpu_count()} cores (shared), load average before (1/5/15 min) "
        f"{result['machine']['loadavg_before']}\n\n"
        f"| stream | requests | p50 (ms) | p99 (ms) | max (ms) | past {args.timeout:g} s | answers |\n"
        f"| --- | --- | --- | --- | --- | --- | --- |\n{rows}\n"
        f"Busy session's records not yet applied at the end: {result['busy_records_not_yet_applied_at_end']}\n"
    )  # fmt: skip
    write_results(OUT / f"{args.name}.md", md)
    print(md)


if __name__ == "__main__":
    main()
