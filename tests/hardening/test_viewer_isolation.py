"""Issue 16 finding 7, the viser ports: on a real ``semmap serve`` with a session viewer and a community viewer open,
the server's whole process tree listens on one TCP port of this machine's network, the API's. The viser servers
run in the viewer host, a child process in a network namespace of its own, and answer only through the
authenticated proxy. With ``SEMMAP_VIEWER_ISOLATION=loopback`` (what a machine without user namespaces gets)
their ports are on the host's loopback again and ``/api/health`` says so."""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
import viser
import websockets

from server.netns import probe
from tests.server.service_helpers import ROOT, ServerProcess, post_tour, route_archive, wait_for_job

PROTO = [f"viser-v{viser.__version__}"]


def _listening_ports(pid: str = "self") -> dict[int, int]:
    """Socket inode -> port of every listening TCP socket in process ``pid``'s network namespace (``self``: this
    process's, the host's; psutil reads this process's tables only)."""
    found: dict[int, int] = {}
    for table in (f"/proc/{pid}/net/tcp", f"/proc/{pid}/net/tcp6"):
        with open(table, encoding="ascii") as f:
            for line in f.readlines()[1:]:
                cols = line.split()
                if cols[3] == "0A":  # TCP_LISTEN
                    found[int(cols[9])] = int(cols[1].rsplit(":", 1)[1], 16)
    return found


def _socket_inodes(pid: int) -> set[int]:
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:  # closed meanwhile
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    return inodes


def _tree(server: ServerProcess) -> list[psutil.Process]:
    root = psutil.Process(server.proc.pid)
    return [root, *root.children(recursive=True)]


def _listening_on_this_host(server: ServerProcess) -> set[int]:
    """The TCP ports the server's process tree listens on in this machine's network namespace."""
    host = _listening_ports()
    return {host[i] for p in _tree(server) for i in _socket_inodes(p.pid) if i in host}


async def _first_bytes(url: str, cookie: str | None) -> int:
    headers = {"Cookie": cookie} if cookie else {}
    async with websockets.connect(url, subprotocols=PROTO, additional_headers=headers, max_size=None,  # type: ignore[arg-type]
                                  open_timeout=120) as ws:  # fmt: skip
        return len(await asyncio.wait_for(ws.recv(), timeout=120))


def _refused(url: str) -> int | None:
    """The status (or close code) the proxy answers a websocket without a ticket with (None: it served it)."""
    try:
        asyncio.run(_first_bytes(url, None))
    except websockets.exceptions.ConnectionClosed as exc:
        return exc.rcvd.code if exc.rcvd is not None else -1
    except websockets.exceptions.InvalidStatus as exc:
        return exc.response.status_code
    return None


def _open_viewers(server: ServerProcess, tour_records: list[dict], tmp: Path) -> tuple[dict, dict, str, str]:
    """A session viewer and a community viewer, each opened through the API and read through its proxy."""
    from mapping.urban.synthetic_route import simulate_route

    c = server.client()
    sid = c.post("/api/sessions", json={"particles": 1}).json()["id"]
    post_tour(c, sid, tour_records[:80])
    root = tmp / "route"
    simulate_route(root, rng=np.random.default_rng(0), n_frames=40, n_areas=2, width=120, height=90)
    r = c.post("/api/jobs/communities", files={"file": ("route.tar.gz", route_archive(root))},
               data={"algorithm": "louvain", "resolution": "1.0", "seed": "3"})  # fmt: skip
    assert r.status_code == 202, r.text
    job = r.json()["job"]
    assert wait_for_job(c, job)["state"] == "done"
    session_viewer = c.get(f"/api/sessions/{sid}/viewer").json()
    job_viewer = c.get(f"/api/jobs/{job}/viewer").json()
    ticket = session_viewer["url"].split("ticket=", 1)[1]
    job_ticket = job_viewer["url"].split("ticket=", 1)[1]
    ws = f"ws://127.0.0.1:{server.port}"
    # Both answer through the API with their tickets, and refuse without.
    assert asyncio.run(_first_bytes(f"{ws}/viewer/{sid}", f"semmap_viewer={ticket}")) > 1000
    assert asyncio.run(_first_bytes(f"{ws}/api/jobs/{job}/viewer", f"semmap_job_viewer={job_ticket}")) > 1000
    assert _refused(f"{ws}/viewer/{sid}") == 403  # closed before the handshake is accepted
    assert _refused(f"{ws}/api/jobs/{job}/viewer") == 403  # closed before the handshake is accepted
    return session_viewer, job_viewer, sid, job


@pytest.fixture
def data(tmp_path: Path) -> Path:
    return tmp_path / "data"


def test_no_viser_port_is_reachable_on_this_host(data: Path, tour_records: list[dict]) -> None:
    problem = probe()
    if problem is not None:
        pytest.skip(f"this machine has no user namespaces ({problem})")
    server = ServerProcess(data)
    try:
        session_viewer, job_viewer, _sid, _job = _open_viewers(server, tour_records, data.parent)
        assert _listening_on_this_host(server) == {server.port}
        assert server.client().get("/api/health").json()["viewer_isolation"] == "namespace"
        # The viser servers exist: the viewer host listens on both ports, in its own namespace.
        own_net = os.readlink("/proc/self/ns/net")
        hosts = [p for p in _tree(server) if os.readlink(f"/proc/{p.pid}/ns/net") != own_net]
        assert len(hosts) == 1, [p.cmdline() for p in hosts]
        inside = _listening_ports(str(hosts[0].pid))
        assert {session_viewer["port"], job_viewer["port"]} <= {inside[i] for i in _socket_inodes(hosts[0].pid) if i in inside}
        # The viewer host dies with the server, even by kill -9 (bounded poll; the forkserver's guard ends it).
        viewer_host = hosts[0]
        server.kill9()
        deadline = time.monotonic() + 30
        while viewer_host.is_running() and viewer_host.status() != psutil.STATUS_ZOMBIE and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not viewer_host.is_running() or viewer_host.status() == psutil.STATUS_ZOMBIE, "the viewer host outlived kill -9"
    finally:
        server.stop()


def test_loopback_isolation_is_reported_and_still_served(data: Path, tour_records: list[dict]) -> None:
    """What a machine without user namespaces gets: the viser ports on the host's loopback, said by /api/health."""
    server = ServerProcess(data, env={"SEMMAP_VIEWER_ISOLATION": "loopback"})
    try:
        warning = ("viewer: no network namespace for the viser servers (viewer_isolation is loopback in the settings): "
                   "they will listen on the host's loopback, where any local user can connect to them")  # fmt: skip
        assert warning in server.log_text()  # said at start, before any viewer
        session_viewer, job_viewer, _sid, _job = _open_viewers(server, tour_records, data.parent)
        assert server.client().get("/api/health").json()["viewer_isolation"] == "loopback"
        assert _listening_on_this_host(server) == {server.port, session_viewer["port"], job_viewer["port"]}
    finally:
        server.stop()



def test_a_process_that_cannot_isolate_says_why() -> None:
    """The fallback's reason is named: the kernel refuses a new user namespace to a threaded process."""
    code = ("import threading, time; threading.Thread(target=time.sleep, args=(30,), daemon=True).start(); "
            "from server.netns import isolate; print(isolate())")  # fmt: skip
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120, check=True)
    assert done.stdout.strip() == "unshare(CLONE_NEWUSER | CLONE_NEWNET): Invalid argument", done.stdout + done.stderr
