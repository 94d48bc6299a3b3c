"""Entry point of the ``semmap`` console script: the mapping CLI plus the server's commands."""

from __future__ import annotations

import threading
import time

import typer

from mapping.cli import app


def _uvicorn_server(host: str, port: int, data: str, *, viewer: bool = True):  # type: ignore[no-untyped-def]
    import uvicorn

    from server.app import create_app
    from server.settings import DataFolderError, Settings

    settings = Settings.from_env(data_dir=data, viewer=viewer)
    try:
        application = create_app(settings=settings)
    except DataFolderError as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(code=2) from None
    config = uvicorn.Config(application, host=host, port=port, log_level="info")
    return uvicorn.Server(config), application


@app.command("serve")
def serve(
    host: str = typer.Option("127.0.0.1", help="address to bind (loopback by default)"),
    port: int = typer.Option(8000, help="TCP port"),
    data: str = typer.Option(".semmap-data", help="data folder (SQLite, blobs, token)"),
    viewer: bool = typer.Option(True, help="start a viser viewer per session on demand"),
) -> None:
    """Start the semmap web service."""
    server, _ = _uvicorn_server(host, port, data, viewer=viewer)
    typer.echo(f"semmap: tour page at http://{host}:{port}/ (log in with the API token)")
    server.run()


@app.command("demo")
def demo(
    port: int = typer.Option(8000, help="TCP port on 127.0.0.1"),
    data: str = typer.Option(".semmap-demo", help="data folder of the demo server"),
    rooms: int = typer.Option(3, min=1, help="rooms the simulated tour visits"),
    seed: int = typer.Option(0, help="seed of the generated floor and the tour"),
    speed: float = typer.Option(4.0, min=0.0, help="replay pace, tour seconds per second (0 = at once)"),
) -> None:
    """Simulate a guided tour, serve it as a demo session being replayed, and print the tour page's URL."""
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


def main() -> None:
    app()


if __name__ == "__main__":
    main()
