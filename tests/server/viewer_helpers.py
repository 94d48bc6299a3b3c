"""Helpers of the viewer tests: an asymmetric simulated floor fed to an in-process session, and a real
websocket client of a viser server (so the server has a ``ClientHandle`` to draw into)."""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import msgspec
import viser
import websockets

from mapping.simulation.raycast import cast_rays

RES = 0.05  # metres per pixel of the simulated floor


def l_floor() -> np.ndarray:
    """An L-shaped floor, 16 m x 9 m (row 0 = top = y 9 m): a 16 x 3.5 m leg along the bottom and a
    4 x 5.5 m leg up the left end, walls 0.2 m thick. No mirror or transpose maps it onto itself."""
    h, w = int(9 / RES), int(16 / RES)
    occ = np.ones((h, w), bool)
    y = lambda m: h - int(m / RES)  # noqa: E731 (a y in metres to the row below it)
    x = lambda m: int(m / RES)  # noqa: E731
    occ[y(3.5) : y(0.2), x(0.2) : x(15.8)] = False  # the long leg, y 0.2..3.5
    occ[y(8.8) : y(3.4), x(0.2) : x(4.0)] = False  # the short leg, x 0.2..4.0
    return occ


def l_tour(*, range_max: float = 30.0, max_range_beams: bool = False) -> list[dict[str, Any]]:
    """Records of a drive along the long leg (off-centre, y = 1.2 m) then up the short leg, perfect odometry.

    ``max_range_beams``: a quarter of every scan's beams read exactly ``range_max`` (a driver's "no return").
    """
    occ = l_floor()
    path = [(14.5, 1.2), (2.0, 1.2), (2.0, 7.5)]
    poses = []
    for (ax, ay), (bx, by) in zip(path[:-1], path[1:]):
        n = int(np.hypot(bx - ax, by - ay) / 0.25)
        th = float(np.arctan2(by - ay, bx - ax))
        poses += [(ax + (bx - ax) * k / n, ay + (by - ay) * k / n, th) for k in range(n)]
    beams = 361
    inc = 2 * np.pi / beams
    records: list[dict[str, Any]] = []
    for i, (px, py, th) in enumerate(poses):
        t = 0.5 * i
        angles = th - np.pi + inc * np.arange(beams)
        r = cast_rays(occ, RES, [(px, py)], angles, max_range=range_max)
        # cast_rays' frame: x right, y up from the image's bottom-left corner (FloorPlan.world_to_pixel).
        r = np.where(np.isfinite(r), np.round(r, 4), None)
        ranges = [None if v is None else float(v) for v in r]
        if max_range_beams:
            ranges = [range_max if k % 4 == 0 else v for k, v in enumerate(ranges)]
        records.append({"t": t, "type": "odometry", "x": px, "y": py, "theta": th})
        records.append({"t": t + 0.01, "type": "scan", "angle_min": -np.pi, "angle_increment": inc,
                        "range_min": 0.05, "range_max": range_max, "ranges": ranges})  # fmt: skip
    return records


@contextmanager
def in_process_session(tmp_path: Path, records: list[dict[str, Any]], *, particles: int = 2) -> Iterator[Any]:
    """A :class:`LiveSession` with its mapper in this process, fed ``records`` (applied when this yields)."""
    from mapping.events import event_from_record
    from server.live_session import LiveSession
    from server.store import Record, SessionRow, Store

    store = Store(tmp_path / "db.sqlite3", tmp_path / "blobs")
    row = SessionRow("s1", "", 0.0, particles, 0, True)
    store.add_session(row)
    live = LiveSession(row, store)
    try:
        bodies = [Record.of(event_from_record(r)) for r in records]  # type: ignore[union-attr]
        with live.append_lock:
            live.append(bodies)
        live.wait()
        yield live
    finally:
        live.stop()
        store.close()


CAMERA = {
    "type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [0.0, 0.0, 20.0], "fov": 1.0,
    "near": 0.01, "far": 1000.0, "image_height": 480, "image_width": 640, "look_at": [0.0, 0.0, 0.0],
    "up_direction": [0.0, 0.0, 1.0],
}  # fmt: skip


@contextmanager
def viser_client(port: int) -> Iterator[None]:
    """A websocket client of the viser server on ``port``, connected (and reading) until the block ends."""
    stop = threading.Event()
    connected = threading.Event()
    errors: list[BaseException] = []

    async def run() -> None:
        url = f"ws://127.0.0.1:{port}"
        async with websockets.connect(url, subprotocols=[f"viser-v{viser.__version__}"], max_size=None) as ws:  # type: ignore[list-item]
            # viser counts a client as connected at its first camera message (what a browser sends on load).
            await ws.send(msgspec.msgpack.encode(CAMERA))
            connected.set()
            while not stop.is_set():
                try:
                    await asyncio.wait_for(ws.recv(), timeout=0.2)
                except asyncio.TimeoutError:
                    pass

    def main() -> None:
        try:
            asyncio.run(run())
        except BaseException as exc:  # noqa: BLE001 (re-raised in the test's thread)
            errors.append(exc)
            connected.set()

    th = threading.Thread(target=main, daemon=True)
    th.start()
    try:
        assert connected.wait(60), "the viser websocket did not connect"
        if errors:
            raise errors[0]
        yield
    finally:
        stop.set()
        th.join(30)
    if errors:
        raise errors[0]


def wait_for(predicate: Any, what: str, *, timeout: float = 120.0) -> Any:
    """Poll ``predicate`` (bounded) until it returns a truthy value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")
