"""Server-side routes of community jobs: a path under the server's data root, checked, then read in place.

``POST /api/jobs/communities`` takes an uploaded archive (``file``) or a ``path`` relative to
:attr:`server.settings.Settings.data_root` (``$SEMMAP_DATA``). The path is checked twice: when the job
is posted (the client gets a 422 naming ``path``) and when the job body starts (a job resumed after a
restart, or the data root changed under it, fails naming ``path`` instead of reading elsewhere).
"""

from __future__ import annotations

from pathlib import Path

from mapping.errors import InputError, InputErrors, SemmapError
from mapping.urban.route import Route

ROUTE_FILE = "frames.jsonl"
ROUTE_ARCHIVE_SUFFIXES = (".tar.gz", ".tgz", ".tar", ".zip")
_IMAGE_KEYS = ("labels", "disparity", "depth", "left", "right")


class RoutePathError(SemmapError):
    """A ``path`` form field the server will not read; the message starts with ``path:``."""


def normalised(given: str) -> str:
    """The path as stored and shown: ``./a/b/`` → ``a/b`` (``..`` is kept; resolving decides about it)."""
    return str(Path(given))


def resolve_route_path(data_root: Path | None, given: str) -> Path:
    """The route folder or archive ``given`` names under ``data_root``, resolved (symlinks followed).

    Rejected: no data root configured, an absolute path, a path that resolves outside the root (``..``,
    a symbolic link pointing out), a path that does not exist, a folder without ``frames.jsonl``, a file
    that is not a route archive. ``..`` that stays inside the root is accepted.
    """
    if data_root is None:
        raise RoutePathError("path: server-side routes are off (the server has no data root; set SEMMAP_DATA)")
    if Path(given).is_absolute():
        raise RoutePathError(f"path: {given!r} is absolute; give it relative to the server's data root")
    try:
        base = data_root.resolve(strict=True)
    except (OSError, RuntimeError):
        raise RoutePathError("path: the server's data root does not exist") from None
    try:
        # Non-strict: a dangling link or missing tail still resolves, so "outside" wins over "missing"
        # and a client cannot probe which files exist outside the root.
        target = (base / given).resolve()
    except (OSError, RuntimeError, ValueError):  # a symlink loop, a NUL byte
        raise RoutePathError(f"path: {given!r} is not a usable path") from None
    if not target.is_relative_to(base):
        raise RoutePathError(f"path: {given!r} leads outside the server's data root")
    try:
        exists, is_dir = target.exists(), target.is_dir()
        is_route_folder = is_dir and (target / ROUTE_FILE).is_file()
        is_archive = target.is_file() and target.name.lower().endswith(ROUTE_ARCHIVE_SUFFIXES)
    except OSError:  # a name too long for the file system
        raise RoutePathError(f"path: {given!r} is not a usable path") from None
    if not exists:
        raise RoutePathError(f"path: {given!r} does not exist under the server's data root")
    if is_dir and not is_route_folder:
        raise RoutePathError(f"path: {given!r} holds no {ROUTE_FILE} (not an urban route folder)")
    if not is_dir and not is_archive:
        raise RoutePathError(f"path: {given!r} is neither a route folder nor a .zip/.tar.gz route archive")
    return target


def check_images_inside(route: Route, allowed: list[Path], *, outside: str = "the server's data root") -> None:
    """Every image a route names must resolve inside one of ``allowed`` (resolved folders).

    A route folder under the data root may name its images by relative or absolute paths (the CamVid
    route names the shared label images in place); the check keeps a job from reading, through
    ``frames.jsonl`` or a symbolic link in the folder, files outside what the server exposes (for an
    upload: outside the extracted archive). Errors are ``frames.jsonl:LINE: KEY: ...`` like the route
    reader's own, ``outside`` naming what the image left.
    """
    errors: list[InputError] = []
    for frame in route.frames:
        for key in _IMAGE_KEYS:
            path: Path | None = getattr(frame, key)
            if path is None:
                continue
            real = path.resolve()
            if not any(real.is_relative_to(a) for a in allowed):
                shown = path.relative_to(route.root) if path.is_relative_to(route.root) else path
                errors.append(InputError(route.root / ROUTE_FILE, frame.line, key,
                                         f"{shown} leads outside {outside}"))  # fmt: skip
    if errors:
        raise errors[0] if len(errors) == 1 else InputErrors(errors)
