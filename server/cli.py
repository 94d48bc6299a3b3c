"""The server's commands of the ``semmap`` CLI, run by :mod:`mapping.cli.serve`.

``mapping/cli/serve.py`` declares ``semmap serve`` and ``semmap demo`` (so ``semmap --help`` lists them
without importing the server) and calls :func:`serve` or :func:`demo` here when one of them runs.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

import typer


def _uvicorn_server(host: str, port: int, data: str, *, viewer: bool = True, access_log: bool = True,  # type: ignore[no-untyped-def]
                    log_level: str = "info", camera_model: str | None = None):
    import uvicorn
    from pydantic import ValidationError

    from server.app import create_app
    from server.settings import DataFolderError, Settings

    try:
        settings = Settings.from_env(data_dir=data, viewer=viewer, camera_model=camera_model)
    except ValidationError as exc:
        for err in exc.errors():
            typer.echo(f"semmap: {'.'.join(str(x) for x in err['loc'])}: {err['msg']}", err=True)
        raise typer.Exit(code=2) from None
    try:
        application = create_app(settings=settings)
    except DataFolderError as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(code=2) from None
    config = uvicorn.Config(application, host=host, port=port, log_level=log_level, access_log=access_log)
    return uvicorn.Server(config), application


def serve(host: str, port: int, data: str, *, viewer: bool, camera_model: str | None = None) -> None:
    """Start the semmap web service on HOST:PORT with its data folder DATA; runs until stopped."""
    server, _ = _uvicorn_server(host, port, data, viewer=viewer, camera_model=camera_model)
    typer.echo(f"semmap: tour page at http://{host}:{port}/ (log in with the API token)")
    server.run()


def follow_demo(client, session: str, *, base: str, data: str, stop: Callable[[], bool]) -> None:  # type: ignore[no-untyped-def]
    """A rich progress bar of the demo session's mapping (records applied, nodes, regions, ESS) until it is
    finished, then where the result is. ESS is read only while the mapper has caught up (a read waits for it)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    ess = ""
    with Progress(
        TextColumn("[bold]mapping the demo tour"), BarColumn(bar_width=None), TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
    ) as bar:
        task = bar.add_task("demo", total=None, info="")
        while not stop():
            s = client.get(f"/api/sessions/{session}").json()
            if s["state"] == "ready" and s["nodes"]:
                p = client.get(f"/api/sessions/{session}/particles").json()
                ess = f", ESS {p['ess']:.1f}/{len(p['particles'])}"
            bar.update(task, total=max(s["events"], 1), completed=s["applied"],
                       info=f"{s['nodes']} nodes, {s['regions']} regions{ess}")  # fmt: skip
            if s["state"] in ("finished", "error"):
                break
            time.sleep(0.5)
        if s["state"] == "finished" and not stop():
            p = client.get(f"/api/sessions/{session}/particles").json()
            ess = f", ESS {p['ess']:.1f}/{len(p['particles'])}"
            bar.update(task, completed=s["applied"], info=f"{s['nodes']} nodes, {s['regions']} regions{ess}")
    if stop():
        return
    if s["state"] == "error":
        typer.echo(f"semmap demo: session {session} failed: {s['error']}", err=True)
        return
    url = f"{base}/api/sessions/{session}/map"
    typer.echo(
        f"semmap demo: mapped {s['nodes']} nodes into {s['regions']} regions{ess}; the server keeps it in "
        f"{Path(data).resolve()}.\n"
        f"The map: {url} (with the token; ?format=geojson|tum|occupancy|spark-dsg for the downloads)\n"
    )


def demo(port: int, data: str, *, rooms: int, seed: int, speed: float, access_log: bool = False) -> None:
    """Serve on 127.0.0.1:PORT a demo session replaying a simulated ROOMS-room tour; print the tour page's URL,
    then the mapping's progress and where the map is. Uvicorn says only warnings and errors unless
    ``access_log`` (then also its start-up lines and a line per request)."""
    server, application = _uvicorn_server("127.0.0.1", port, data, access_log=access_log,
                                          log_level="info" if access_log else "warning")
    token: str = application.state.token
    base = f"http://127.0.0.1:{port}"

    def start_demo() -> None:
        import httpx

        while not server.started:
            if server.should_exit:
                return
            time.sleep(0.05)
        headers = {"Authorization": f"Bearer {token}"}
        with httpx.Client(base_url=base, headers=headers, timeout=120) as client:
            session = client.post("/api/sessions", json={"particles": 5, "seed": seed, "name": "demo tour"}).json()
            client.post(f"/api/sessions/{session['id']}/simulate", json={"seed": seed, "rooms": rooms, "speed": speed})
            typer.echo(
                f"\nsemmap demo: session {session['id']} is replaying a simulated {rooms}-room tour.\n"
                f"Open the tour page:  {base}/?session={session['id']}#token={token}\n"
                "(Ctrl+C stops the server.)\n"
            )
            try:
                follow_demo(client, session["id"], base=base, data=data, stop=lambda: server.should_exit)
            except httpx.HTTPError as exc:  # the server stopping mid-poll
                if not server.should_exit:
                    typer.echo(f"semmap demo: progress stopped: {exc}", err=True)

    threading.Thread(target=start_demo, name="semmap-demo", daemon=True).start()
    server.run()
