"""``semmap serve`` and ``semmap demo``: the web service's commands.

Declared here so that ``semmap --help`` and ``semmap serve --help`` list them, while the library CLI imports
no part of the server: the server (FastAPI, uvicorn) is imported only when one of these commands runs.
"""

from __future__ import annotations

from typing import Annotated

import typer


def register(app: typer.Typer) -> None:
    @app.command("serve")
    def serve_cmd(
        host: Annotated[str, typer.Option("--host", help="address to bind (loopback by default)")] = "127.0.0.1",
        port: Annotated[int, typer.Option("--port", help="TCP port")] = 8000,
        data: Annotated[str, typer.Option("--data", help="data folder (SQLite, blobs, token)")] = ".semmap-data",
        viewer: Annotated[
            bool, typer.Option("--viewer/--no-viewer", help="start a viser viewer per session on demand")
        ] = True,
        camera_model: Annotated[str | None, typer.Option(
            "--camera-model", help="camera scene classifier of every session: 'builtin' (the shipped one), a model "
            "JSON from `semmap train-camera`, or 'none' (default: $SEMMAP_CAMERA_MODEL, else builtin)")] = None,
    ) -> None:
        """Start the semmap web service."""
        from server.cli import serve

        serve(host, port, data, viewer=viewer, camera_model=camera_model)

    @app.command("demo")
    def demo_cmd(
        port: Annotated[int, typer.Option("--port", help="TCP port on 127.0.0.1")] = 8000,
        data: Annotated[str, typer.Option("--data", help="data folder of the demo server")] = ".semmap-demo",
        rooms: Annotated[int, typer.Option("--rooms", min=1, help="rooms the simulated tour visits")] = 3,
        seed: Annotated[int, typer.Option("--seed", help="seed of the generated floor and the tour")] = 0,
        speed: Annotated[
            float, typer.Option("--speed", min=0.0, help="replay pace, tour seconds per second (0 = at once)")
        ] = 4.0,
        access_log: Annotated[
            bool, typer.Option("--access-log/--no-access-log", help="print uvicorn's line per request (off: the URL stays in view)")
        ] = False,
    ) -> None:
        """Simulate a guided tour, serve it as a demo session being replayed, print the tour page's URL, the
        mapping's progress and where the map is."""
        from server.cli import demo

        demo(port, data, rooms=rooms, seed=seed, speed=speed, access_log=access_log)
