"""Extraction of a tour or route archive (``.zip``, ``.tar.gz``/``.tgz``/``.tar``) that cannot leave its folder.

Every member is checked before anything is written: no absolute path, no ``..``, no link of any kind
(symbolic or hard), no device or FIFO, no path of more than :data:`~mapping.io.limits.MAX_MEMBER_PARTS`
parts, and the unpacked size within :func:`~mapping.io.limits.unpacked_cap`. A bad member is an
:class:`InputError` naming the archive and the member (``archive: member: reason``); nothing is
extracted then.

Links are refused rather than checked: a link that is harmless on its own can point another member's
path outside the folder once an earlier link exists on disk (``d -> .``, ``d/l -> ..``, then
``d/l/x``), and link chains longer than ``PATH_MAX`` defeat ``os.path.realpath`` and with it the stdlib
``data`` filter of unpatched interpreters (CVE-2025-4517). Members are then written by this module,
never by ``extractall``: each folder is opened relative to its parent's descriptor with ``O_NOFOLLOW``
and each file created with ``O_CREAT | O_EXCL | O_NOFOLLOW``, so no write follows a link, whatever is
on disk, and no file is overwritten.
"""

from __future__ import annotations

import os
import stat
import tarfile
import zipfile
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path, PurePosixPath
from typing import IO

from mapping.errors import InputError
from mapping.io.limits import MAX_MEMBER_PARTS, MAX_UNPACKED_BYTES, unpacked_cap
from mapping.io.tour_log import TOUR_FILE

ARCHIVE_SUFFIXES = (".zip", ".tar.gz", ".tgz", ".tar")
_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
_FILE_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
_COPY_CHUNK = 1 << 20


def is_archive(path: str | Path) -> bool:
    """True for a file whose name ends in one of :data:`ARCHIVE_SUFFIXES`."""
    name = Path(path).name.lower()
    return Path(path).is_file() and name.endswith(ARCHIVE_SUFFIXES)


def extract_archive(archive: str | Path, dest: str | Path, *, max_bytes: int = MAX_UNPACKED_BYTES) -> Path:
    """Check then extract ``archive`` into ``dest``; returns the tour folder (where ``tour.jsonl`` is).

    The one extraction of the project: the log job, the community job and :func:`mapping.io.sources.open_events`
    all call it. ``max_bytes`` is the absolute cap on the unpacked size (the size-relative cap applies too).
    """
    a = Path(archive)
    where = str(a)
    out = Path(dest)
    out.mkdir(parents=True, exist_ok=True)
    name = a.name.lower()
    try:
        cap = unpacked_cap(a.stat().st_size, max_bytes=max_bytes)
        if name.endswith(".zip"):
            _extract_zip(a, where, out, cap)
        elif name.endswith((".tar.gz", ".tgz", ".tar")):
            _extract_tar(a, where, out, cap)
        else:
            raise InputError(where, 0, "", f"not a tour archive (expected one of {', '.join(ARCHIVE_SUFFIXES)})")
    except (zipfile.BadZipFile, tarfile.TarError, EOFError, OSError, zlib.error, NotImplementedError, RuntimeError) as exc:
        # RuntimeError and NotImplementedError: zipfile's encrypted members and unknown compression methods.
        raise InputError(where, 0, "", f"cannot read archive ({_os_reason(exc)})") from None
    return find_tour_folder(out, where=where)


def find_tour_folder(root: Path, *, where: str) -> Path:
    """The shallowest folder under ``root`` holding ``tour.jsonl``."""
    found = sorted(root.rglob(TOUR_FILE), key=lambda p: (len(p.parts), str(p)))
    if not found:
        raise InputError(where, 0, "", f"holds no {TOUR_FILE}")
    return found[0].parent


def _os_reason(exc: BaseException) -> str:
    # An OSError names the absolute path it failed on; the caller names the archive already.
    return exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)


def _check_name(archive: str, name: str) -> PurePosixPath:
    if "\x00" in name:
        raise InputError(archive, 0, name, "name holds a NUL byte")
    if name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":"):
        raise InputError(archive, 0, name, "absolute path, outside the extraction folder")
    parts = PurePosixPath(name.replace("\\", "/")).parts
    if ".." in parts:
        raise InputError(archive, 0, name, "'..' leads outside the extraction folder")
    if len(parts) > MAX_MEMBER_PARTS:
        raise InputError(archive, 0, name, f"more than {MAX_MEMBER_PARTS} path parts")
    return PurePosixPath(*parts) if parts else PurePosixPath(".")


def _refuse_link(archive: str, name: str, target: str, *, hard: bool) -> InputError:
    kind = "hard link" if hard else "symbolic link"
    shown = target if len(target) <= 80 else target[:77] + "..."
    return InputError(archive, 0, name, f"is a {kind} (to {shown!r}); archives with links are refused")


def _check_size(archive: str, name: str, total: int, cap: int) -> None:
    if total > cap:
        raise InputError(archive, 0, name, f"unpacked size exceeds {cap} bytes (the cap for an archive of this size)")


def _extract_zip(a: Path, where: str, out: Path, cap: int) -> None:
    with zipfile.ZipFile(a) as zf:
        infos = zf.infolist()
        total = 0
        for info in infos:
            _check_name(where, info.filename)
            mode = info.external_attr >> 16
            if stat.S_ISLNK(mode):
                target = zf.read(info).decode("utf-8", errors="replace") if info.file_size < 4096 else "..."
                raise _refuse_link(where, info.filename, target, hard=False)
            if stat.S_IFMT(mode) not in (0, stat.S_IFREG, stat.S_IFDIR):  # 0: writer stored no file type
                raise InputError(where, 0, info.filename, "is not a regular file or folder")
            total += info.file_size
            _check_size(where, info.filename, total, cap)
        budget = _Budget(where, cap)
        with _Writer(out, where) as w:
            for info in infos:
                rel = _check_name(where, info.filename)
                if info.is_dir() or stat.S_ISDIR(info.external_attr >> 16):
                    w.folder(info.filename, rel)
                else:
                    w.file(info.filename, rel, lambda info=info: zf.open(info), budget)


def _extract_tar(a: Path, where: str, out: Path, cap: int) -> None:
    with tarfile.open(a, "r:*") as tf:
        members = tf.getmembers()
        total = 0
        for m in members:
            _check_name(where, m.name)
            if m.issym() or m.islnk():
                raise _refuse_link(where, m.name, m.linkname, hard=m.islnk())
            if not (m.isreg() or m.isdir()):
                raise InputError(where, 0, m.name, "is not a regular file or folder")
            total += m.size
            _check_size(where, m.name, total, cap)
        budget = _Budget(where, cap)
        with _Writer(out, where) as w:
            for m in members:
                rel = _check_name(where, m.name)
                if m.isdir():
                    w.folder(m.name, rel)
                else:
                    w.file(m.name, rel, lambda m=m: _tar_member(tf, m), budget)


def _tar_member(tf: tarfile.TarFile, m: tarfile.TarInfo) -> IO[bytes]:
    fh = tf.extractfile(m)
    assert fh is not None  # a regular member always has data
    return fh


class _Budget:
    """Bytes actually written, against the cap (the declared sizes were checked already; this holds if they lie)."""

    def __init__(self, where: str, cap: int) -> None:
        self.where, self.cap, self.used = where, cap, 0

    def spend(self, name: str, n: int) -> None:
        self.used += n
        _check_size(self.where, name, self.used, self.cap)


class _Writer:
    """Creates folders and files under one open folder, every step relative to a descriptor and never through a link."""

    def __init__(self, root: Path, where: str) -> None:
        self.root, self.where = root, where
        self.fd = -1

    def __enter__(self) -> _Writer:
        self.fd = os.open(self.root, _DIR_FLAGS)
        return self

    def __exit__(self, *exc: object) -> None:
        os.close(self.fd)

    @contextmanager
    def _parent(self, name: str, parts: tuple[str, ...]) -> Iterator[int]:
        """A descriptor of the folder ``parts`` under the root, each folder made or opened without following links."""
        fds: list[int] = []
        cur = self.fd
        try:
            for part in parts:
                try:
                    os.mkdir(part, 0o700, dir_fd=cur)
                except FileExistsError:
                    pass
                try:
                    cur = os.open(part, _DIR_FLAGS, dir_fd=cur)
                except OSError:
                    raise InputError(self.where, 0, name, f"{part!r} exists and is not a folder") from None
                fds.append(cur)
            yield cur
        finally:
            for fd in reversed(fds):
                os.close(fd)

    def folder(self, name: str, rel: PurePosixPath) -> None:
        if rel.parts:
            with self._parent(name, rel.parts):
                pass

    def file(self, name: str, rel: PurePosixPath, source: Callable[[], IO[bytes]], budget: _Budget) -> None:
        if not rel.parts:
            raise InputError(self.where, 0, name, "is a file without a name")
        with self._parent(name, rel.parts[:-1]) as parent:
            try:
                fd = os.open(rel.parts[-1], _FILE_FLAGS, 0o600, dir_fd=parent)
            except FileExistsError:
                raise InputError(self.where, 0, name, "appears twice in the archive") from None
            with os.fdopen(fd, "wb") as dst, source() as src:
                while chunk := src.read(_COPY_CHUNK):
                    budget.spend(name, len(chunk))
                    dst.write(chunk)
