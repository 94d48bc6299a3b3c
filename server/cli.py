"""The server's commands of the ``semmap`` CLI, run by :mod:`mapping.cli.serve`.

``mapping/cli/serve.py`` declares ``semmap serve`` and ``semmap demo`` (so ``semmap --help`` lists them
without importing the server) and calls :func:`serve` or :func:`demo` here when one of them runs.
"""

from __future__ import annotations

import threading
import time

import typer


def _uvicorn_server(host: str, port: int, data: str, *, viewer: bool = True,  # type: ignore[no-untyped-def]
                    camera_model: str | None = None):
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
    config = uvicorn.Config(application, host=host, port=port, log_level="info")
    return uvicorn.Server(config), application


def serve(host: str, port: int, data: str, *, viewer: bool, camera_model: str | None = None) -> None:
    """Start the semmap web service on HOST:PORT with its data folder DATA; runs until stopped."""
    server, _ = _uvicorn_server(host, port, data, viewer=viewer, camera_model=camera_model)
    typer.echo(f"semmap: tour page at http://{host}:{port}/ (log in with the API token)")
    server.run()


def demo(port: int, data: str, *, rooms: int, seed: int, speed: float) -> None:
    """Serve on 127.0.0.1:PORT a demo session replaying a simulated ROOMS-room tour; print the tour page's URL."""
    server, application = _uvicorn_server("127.0.0.1", port, data)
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

    threading.Thread(target=start_demo, name="semmap-demo", daemon=True).start()
    server.run()
