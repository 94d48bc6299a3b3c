"""Entry point of the ``semmap`` console script: the mapping CLI plus the server's commands."""

from __future__ import annotations

import typer

from mapping.cli import app


@app.command("serve")
def serve(
    host: str = typer.Option("127.0.0.1", help="address to bind (loopback by default)"),
    port: int = typer.Option(8000, help="TCP port"),
    data: str = typer.Option(".semmap-data", help="data folder (SQLite, blobs, token)"),
) -> None:
    """Start the semmap web service."""
    import uvicorn

    from server.app import create_app

    uvicorn.run(create_app(data_dir=data), host=host, port=port, log_level="info")


def main() -> None:
    app()


if __name__ == "__main__":
    main()
