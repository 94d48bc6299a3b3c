"""The service's one settings object: where data lives, limits, ticket lifetimes."""

from __future__ import annotations

import ipaddress
import os
from importlib import resources
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator


def _web_dir() -> Path:
    """The browser page's files: ``server/web/`` of an installed wheel (setup.py copies them in at build), else
    ``web/`` at the repository root, beside ``server/`` (a checkout or an editable install: the source)."""
    packaged = resources.files("server") / "web"
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parent.parent / "web"


#: Where ``GET /`` and ``GET /static/*`` read the page from (``Settings.web_dir``'s default).
DEFAULT_WEB_DIR = _web_dir()


#: Fields also read from ``SEMMAP_<NAME>`` (e.g. ``SEMMAP_MAX_SESSIONS``, ``SEMMAP_DENSE_MAX_FRAMES``).
ENV_FIELDS = ("max_sessions", "max_loaded_sessions", "session_idle_seconds", "read_wait_seconds", "read_workers",
              "dense_max_frames", "blob_grace_seconds", "log_batch_pause_seconds", "camera_model",
              "viewer_isolation")  # fmt: skip


class Settings(BaseModel):
    """Everything the app reads at start; built from arguments and ``SEMMAP_*`` environment variables."""

    model_config = ConfigDict(frozen=True)

    data_dir: Path = Field(Path(".semmap-data"), description="SQLite file, blobs and the generated token")
    token: str | None = Field(None, description="API token; None = $SEMMAP_TOKEN, else generated and stored")
    data_root: Path | None = Field(
        None, description="read-only input data ($SEMMAP_DATA): community jobs may name a route folder or archive "
        "under it (form field path), read in place; None = only uploads",
    )
    web_dir: Path = DEFAULT_WEB_DIR
    max_upload_bytes: int = Field(512 * 1024 * 1024, gt=0, description="largest accepted log or image upload")
    # -- request limits and login sessions (server/guard.py, server/auth.py) ------------------------
    max_json_bytes: int = Field(
        32 * 1024 * 1024, gt=0, description="largest body of every route that is not an upload ($SEMMAP_MAX_JSON_BYTES); "
        "a batch of 10,000 of the largest real scans (mit-csail, 361 ranges) is 23.5 MB as httpx sends it",
    )
    upload_overhead_bytes: int = Field(
        1024 * 1024, ge=0, description="multipart framing an upload request may carry beyond max_upload_bytes",
    )
    login_seconds: float = Field(
        7 * 24 * 3600.0, gt=0.0, description="lifetime of a login cookie's server-side session (logout ends it)",
    )
    max_batch_events: int = Field(10_000, gt=0, description="events in one POST /events batch")
    ticket_seconds: float = Field(300.0, gt=0.0, description="lifetime of a signed ?ticket= for SSE and the viewer")
    viewer: bool = Field(True, description="start a viser viewer per session on demand")
    viewer_host: str = Field(
        "127.0.0.1", description="the viser servers' bind address: loopback only (viser has no auth of its own, "
        "the authenticated proxy is the way in)",
    )
    viewer_isolation: Literal["namespace", "loopback"] = Field(
        "namespace", description="namespace: the viser servers run in a child process in a user and network "
        "namespace of its own, where no other process can connect to them (where the machine refuses user "
        "namespaces: as loopback, with a warning); loopback: that process uses the host's network, where every "
        "local user can reach their ports (docs/service.md, 'The viewer host')",
    )
    job_workers: int = Field(2, ge=1, description="threads of the default local job runner")
    mappers: Literal["process", "thread"] = Field(
        "process", description="process: each session's mapper in a child process (the web process stays "
        "responsive); thread: in the web process",
    )
    durability: Literal["process", "power"] = Field(
        "process", description="process: an acknowledged record survives the server being killed (SQLite WAL, "
        "synchronous=NORMAL); power: also a power cut (synchronous=FULL, one fsync per commit, ~4 ms here)",
    )
    switch_interval: float = Field(
        0.001, gt=0.0, description="sys.setswitchinterval: mapper threads hand the GIL to request threads this often",
    )
    # -- sessions in memory and their reads (issue 16: caps, idle unloading, reads that hold no thread) ----------
    max_sessions: int = Field(1000, ge=1, description="sessions the store may hold; creating one more is refused (409)")
    max_loaded_sessions: int = Field(
        16, ge=1, description="sessions in memory at once (each maps in its own process); past it the least recently "
        "used idle one is unloaded, and a request needing one more while all are busy is refused (503)",
    )
    session_idle_seconds: float = Field(
        600.0, gt=0.0, description="a loaded session unused this long (no request, job, backlog or watched viewer) "
        "is unloaded: its mapper process stops; the next use rebuilds it by replaying its records",
    )
    read_wait_seconds: float = Field(
        120.0, gt=0.0, description="how long a read waits for the mapper to apply what was acknowledged before it; "
        "then 503 with Retry-After (the wait holds no thread)",
    )
    read_workers: int = Field(4, ge=1, description="threads that carry reads to mapper processes (one per session at a time)")
    log_batch_pause_seconds: float = Field(
        0.0, ge=0.0, le=60.0, description="a log job pauses this long after each stored batch of 50 events: throttles "
        "how fast a large upload is stored (0 = as fast as the store takes it; the crash-resume tests slow a replay "
        "with it to stop the server midway)",
    )
    # -- jobs, imports, collection (docs/service.md, "The data folder and what is collected") -------------
    paced_job_workers: int = Field(
        8, ge=1, description="threads of the paced lane: replays with a speed (they mostly sleep) run there, so "
        "they never hold the job_workers threads other jobs wait for",
    )
    dense_max_frames: int = Field(
        1000, ge=1, description="largest route a community job builds a graph=dense graph of (its memory and time "
        "grow with frames squared: 2,000 frames took 80 s); larger routes are refused, naming graph=knn",
    )
    camera_model: str = Field(
        "builtin", description="the sessions' camera scene classifier ($SEMMAP_CAMERA_MODEL, `semmap serve "
        "--camera-model`): 'builtin' = mapping/data/camera_classifier.json, a model JSON path, or 'none' = off",
    )
    blob_grace_seconds: float = Field(
        3600.0, ge=0.0, description="an uploaded blob nothing names yet (an image before its event) is kept this "
        "long before collection may remove it",
    )

    @field_validator("camera_model")
    @classmethod
    def _camera_model_loads(cls, value: str) -> str:
        """A model path is read at start, so a bad one stops the server with its name, not a session later."""
        if value.lower() in ("builtin", "none"):
            return value
        from mapping.errors import SemmapError
        from mapping.semantics.scene_classifier import load_classifier

        try:
            model = load_classifier(value)
        except SemmapError as exc:
            raise ValueError(str(exc)) from None
        if model.kind != "camera":
            raise ValueError(f"{value}: a {model.kind} classifier, not a camera one")
        return value

    @field_validator("viewer_host")
    @classmethod
    def _loopback_only(cls, value: str) -> str:
        try:
            loopback = value == "localhost" or ipaddress.ip_address(value).is_loopback
        except ValueError:
            loopback = False
        if not loopback:
            raise ValueError(f"viewer_host: {value!r} is not a loopback address (viser has no authentication)")
        return value

    @property
    def upload_body_limit(self) -> int:
        """The largest request body of an upload route (the file plus its multipart framing)."""
        return self.max_upload_bytes + self.upload_overhead_bytes

    @classmethod
    def from_env(cls, **overrides: object) -> Settings:
        """Arguments win over ``SEMMAP_TOKEN`` / ``SEMMAP_MAX_UPLOAD_BYTES`` / ``SEMMAP_MAX_JSON_BYTES`` /
        ``SEMMAP_DATA`` and ``SEMMAP_<FIELD>`` for the fields in :data:`ENV_FIELDS`; unset ones keep their defaults."""
        values: dict[str, object] = {}
        # The same variable the benchmarks read real data from (the shared read-only data folder).
        if os.environ.get("SEMMAP_DATA"):
            values["data_root"] = Path(os.environ["SEMMAP_DATA"])
        if os.environ.get("SEMMAP_TOKEN"):
            values["token"] = os.environ["SEMMAP_TOKEN"]
        if os.environ.get("SEMMAP_MAX_UPLOAD_BYTES"):
            values["max_upload_bytes"] = int(os.environ["SEMMAP_MAX_UPLOAD_BYTES"])
        if os.environ.get("SEMMAP_MAX_JSON_BYTES"):
            values["max_json_bytes"] = int(os.environ["SEMMAP_MAX_JSON_BYTES"])
        for name in ENV_FIELDS:
            if os.environ.get(f"SEMMAP_{name.upper()}"):
                values[name] = os.environ[f"SEMMAP_{name.upper()}"]
        values.update({k: v for k, v in overrides.items() if v is not None})
        return cls.model_validate(values)

    @property
    def db_path(self) -> Path:
        return self.data_dir / "semmap.sqlite3"

    @property
    def blob_dir(self) -> Path:
        return self.data_dir / "blobs"


class DataFolderError(RuntimeError):
    """The data folder cannot hold the database: the message names the folder and the reason."""


def check_data_folder(folder: Path) -> None:
    """Fail at start, with one line naming ``folder``, when it cannot be written (read-only, full, no rights)."""
    import errno

    reasons = {
        errno.ENOSPC: "is full (no space left on device)",
        errno.EDQUOT: "is full (disk quota exceeded)",
        errno.EROFS: "is on a read-only file system",
        errno.EACCES: "is not writable (permission denied)",
        errno.EPERM: "is not writable (operation not permitted)",
    }
    probe = folder / ".write-probe"
    try:
        # Owner-only: the folder holds the token, the database and every upload.
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        # Big enough that a nearly full disk fails here, not in the middle of the first SQLite commit.
        with probe.open("wb") as fh:
            fh.write(b"\0" * 65536)
            fh.flush()
            os.fsync(fh.fileno())
        probe.unlink()
    except OSError as exc:
        reason = reasons.get(exc.errno or 0, f"cannot be used ({exc.strerror or exc})")
        raise DataFolderError(f"semmap: {folder}: data folder {reason}") from None

