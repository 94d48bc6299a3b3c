"""``/``: the browser guided-tour page and its static files (no auth; the page logs in)."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import FileResponse

router = APIRouter(tags=["web"])


@router.get("/", include_in_schema=False)
def index(request: Request) -> FileResponse:
    return FileResponse(request.app.state.settings.web_dir / "index.html", media_type="text/html")


@router.get("/static/{name}", include_in_schema=False)
def static(name: str, request: Request) -> FileResponse:
    web = request.app.state.settings.web_dir.resolve()
    path = (web / name).resolve()
    # Only plain files directly in web/: no request path reaches the filesystem unchecked.
    if path.parent != web or not path.is_file() or name.startswith("."):
        raise HTTPException(404, f"name: no static file {name!r}")
    return FileResponse(path)
