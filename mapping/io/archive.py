"""Safe extraction of a tour archive (``.zip``, ``.tar.gz``/``.tgz``/``.tar``) into a given folder.

Every member is checked before anything is written: no absolute paths, no ``..``, no link
(symbolic or hard) whose target lands outside the folder, no devices or FIFOs, and a cap on
the unpacked size (archive bombs). A bad member is an :class:`InputError` naming the archive
and the member (``archive: member: reason``); nothing is extracted then.
"""

from __future__ import annotations

import os
import posixpath
import shutil
import stat
import tarfile
import zipfile
from pathlib import Path, PurePosixPath

from mapping.errors import InputError
from mapping.io.tour_log import TOUR_FILE

ARCHIVE_SUFFIXES = (".zip", ".tar.gz", ".tgz", ".tar")
#: Default cap on the unpacked size of one tour archive.
MAX_UNPACKED_BYTES = 4 * 1024**3


def is_archive(path: str | Path) -> bool:
    """True for a file whose name ends in one of :data:`ARCHIVE_SUFFIXES`."""
    name = Path(path).name.lower()
    return Path(path).is_file() and name.endswith(ARCHIVE_SUFFIXES)


def _check_name(archive: str, name: str) -> PurePosixPath:
    if name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":"):
        raise InputError(archive, 0, name, "absolute path, outside the extraction folder")
    parts = PurePosixPath(name.replace("\\", "/")).parts
    if ".." in parts:
        raise InputError(archive, 0, name, "'..' leads outside the extraction folder")
    return PurePosixPath(*parts) if parts else PurePosixPath(".")


def _check_link(archive: str, name: str, rel: PurePosixPath, target: str, *, hard: bool) -> None:
    kind = "hard link" if hard else "symbolic link"
    if target.startswith(("/", "\\")):
        raise InputError(archive, 0, name, f"{kind} to absolute path {target!r} leads outside the extraction folder")
    # A symlink resolves against its own folder; a tar hard link names a member from the root.
    base = "" if hard else str(rel.parent)
    joined = posixpath.normpath(posixpath.join(base, target))
    if joined == ".." or joined.startswith("../"):
        raise InputError(archive, 0, name, f"{kind} to {target!r} leads outside the extraction folder")


def extract_archive(archive: str | Path, dest: str | Path, *, max_bytes: int = MAX_UNPACKED_BYTES) -> Path:
    """Check then extract ``archive`` into ``dest``; returns the tour folder (where ``tour.jsonl`` is)."""
    a = Path(archive)
    where = str(a)
    out = Path(dest)
    out.mkdir(parents=True, exist_ok=True)
    name = a.name.lower()
    try:
        if name.endswith(".zip"):
            _extract_zip(a, where, out, max_bytes)
        elif name.endswith((".tar.gz", ".tgz", ".tar")):
            _extract_tar(a, where, out, max_bytes)
        else:
            raise InputError(where, 0, "", f"not a tour archive (expected one of {', '.join(ARCHIVE_SUFFIXES)})")
    except (zipfile.BadZipFile, tarfile.TarError, EOFError, OSError) as exc:
        raise InputError(where, 0, "", f"cannot read archive ({exc})") from None
    return find_tour_folder(out, where=where)


def find_tour_folder(root: Path, *, where: str) -> Path:
    """The shallowest folder under ``root`` holding ``tour.jsonl``."""
    found = sorted(root.rglob(TOUR_FILE), key=lambda p: (len(p.parts), str(p)))
    if not found:
        raise InputError(where, 0, "", f"holds no {TOUR_FILE}")
    return found[0].parent


def _extract_zip(a: Path, where: str, out: Path, max_bytes: int) -> None:
    with zipfile.ZipFile(a) as zf:
        infos = zf.infolist()
        total = 0
        links: dict[str, str] = {}
        for info in infos:
            rel = _check_name(where, info.filename)
            mode = info.external_attr >> 16
            if stat.S_ISLNK(mode):
                target = zf.read(info).decode("utf-8", errors="replace")
                _check_link(where, info.filename, rel, target, hard=False)
                links[info.filename] = target
            elif stat.S_IFMT(mode) not in (0, stat.S_IFREG, stat.S_IFDIR):  # 0: writer stored no file type
                raise InputError(where, 0, info.filename, "is not a regular file, folder or link")
            total += info.file_size
            if total > max_bytes:
                raise InputError(where, 0, info.filename, f"unpacked size exceeds {max_bytes} bytes")
        for info in infos:
            rel = _check_name(where, info.filename)
            target_path = out / rel
            if info.is_dir():
                target_path.mkdir(parents=True, exist_ok=True)
            elif info.filename in links:
                target_path.parent.mkdir(parents=True, exist_ok=True)
                os.symlink(links[info.filename], target_path)
            else:
                target_path.parent.mkdir(parents=True, exist_ok=True)
                with zf.open(info) as src, target_path.open("wb") as dst:
                    shutil.copyfileobj(src, dst)


def _extract_tar(a: Path, where: str, out: Path, max_bytes: int) -> None:
    with tarfile.open(a, "r:*") as tf:
        members = tf.getmembers()
        total = 0
        for m in members:
            rel = _check_name(where, m.name)
            if m.issym() or m.islnk():
                _check_link(where, m.name, rel, m.linkname, hard=m.islnk())
            elif not (m.isreg() or m.isdir()):
                raise InputError(where, 0, m.name, "is not a regular file, folder or link")
            total += m.size
            if total > max_bytes:
                raise InputError(where, 0, m.name, f"unpacked size exceeds {max_bytes} bytes")
        # The stdlib "data" filter re-checks the same rules (defence in depth) and drops modes we do not need.
        tf.extractall(out, members=members, filter="data")
