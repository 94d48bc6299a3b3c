"""Archives cannot write outside their extraction folder (issue 16, findings 1 and 1b).

The payloads are the public techniques: a zip symlink chain (``d -> .``, ``d/l -> ..``, then ``d/l/x.txt``)
that passes a lexical link check and writes through the links already on disk, one level deeper, a link that
points ``tour/tour.jsonl`` at a file outside, and the tar link chain longer than ``PATH_MAX`` that the stdlib
``data`` filter of Python 3.11.7 cannot resolve (CVE-2025-4517), used for a new file and, through a hard
link, to overwrite an existing one. Each is refused naming the archive and the member, at the library and
through both upload routes of a real server, and nothing appears outside the folder (the parents are listed
before and after).
"""

from __future__ import annotations

import io
import os
import shutil
import stat
import tarfile
import tempfile
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from mapping.errors import InputError
from mapping.io.archive import extract_archive
from mapping.io.sources import open_events
from tests.server.service_helpers import ServerProcess, wait_for_job

ODOM = b'{"t": 0, "type": "odometry", "x": 0, "y": 0, "theta": 0}\n'
SECRET = b'{"t": 7, "type": "utterance", "text": "a file of the host, outside the archive"}\n'
REFUSED = "archives with links are refused"


def _zip(path: Path, members: list[tuple[str, str | bytes]]) -> Path:
    """Members in order; a ``str`` value makes a symbolic link to it, ``bytes`` a regular file."""
    with zipfile.ZipFile(path, "w") as zf:
        for name, value in members:
            if isinstance(value, str):
                info = zipfile.ZipInfo(name)
                info.external_attr = (stat.S_IFLNK | 0o777) << 16
                zf.writestr(info, value)
            else:
                zf.writestr(name, value)
    return path


ZIP_CHAIN = [("d", "."), ("d/l", ".."), ("d/l/x.txt", b"written outside"), ("tour/tour.jsonl", ODOM)]
ZIP_CHAIN_DEEPER = [("d", "."), ("d/l", ".."), ("d/l/m", ".."), ("d/l/m/x.txt", b"two levels up"),
                    ("tour/tour.jsonl", ODOM)]  # fmt: skip
# tour/tour.jsonl -> ../d/l/secret.jsonl, and d/l is the parent folder once d -> . and d/l -> .. exist.
ZIP_TOUR_OUTSIDE = [("tour/tour.jsonl", "../d/l/secret.jsonl"), ("d", "."), ("d/l", "..")]


def _path_max_tar(path: Path, dest_len: int, *, mode: str = "w") -> tuple[Path, str]:
    """The CVE-2025-4517 payload for a destination of ``dest_len`` characters; returns it and its first link target.

    16 links ``a``..``p`` each expand to a long folder name, so the folders fit under PATH_MAX but the final
    link's path does not: ``os.path.realpath`` gives up there and the filter sees every later path as inside.
    ``escape`` then leads to the destination's parent: ``escape/x.txt`` is a new file there, and the hard link
    ``flaglink -> escape/victim.txt`` followed by a regular ``flaglink`` overwrites the existing victim.
    """
    steps = "abcdefghijklmnop"
    comp = "d" * ((os.pathconf("/", "PC_PATH_MAX") - dest_len - 1) // (len(steps) + 1))

    def add(tf: tarfile.TarFile, name: str, kind: bytes, link: str = "", data: bytes = b"") -> None:
        info = tarfile.TarInfo(name)
        info.type, info.linkname, info.size = kind, link, len(data)
        tf.addfile(info, io.BytesIO(data) if data else None)

    with tarfile.open(path, mode) as tf:
        inner = ""
        for step in steps:
            add(tf, os.path.join(inner, comp), tarfile.DIRTYPE)
            add(tf, os.path.join(inner, step), tarfile.SYMTYPE, comp)
            inner = os.path.join(inner, comp)
        linkpath = os.path.join(*steps, "l" * 254)
        add(tf, linkpath, tarfile.SYMTYPE, os.path.join(*[".."] * len(steps)))
        add(tf, "escape", tarfile.SYMTYPE, os.path.join(linkpath, ".."))
        add(tf, "escape/x.txt", tarfile.REGTYPE, data=b"written outside")
        add(tf, "flaglink", tarfile.LNKTYPE, "escape/victim.txt")
        add(tf, "flaglink", tarfile.REGTYPE, data=b"overwritten")
        add(tf, "tour/tour.jsonl", tarfile.REGTYPE, data=ODOM)
    return path, comp


def _shown(target: str) -> str:
    return target if len(target) <= 80 else target[:77] + "..."


def _refusal(read: Callable[[], object]) -> str:
    """The InputError ``read()`` raises, as text; the escape is checked before it, so the first failure shows it."""
    try:
        read()
    except InputError as err:
        return str(err)
    return "(no error)"


def _tree(root: Path) -> set[str]:
    """Every entry under ``root`` (links listed, never followed), relative, ``/``-separated."""
    out = set()
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            out.add(Path(folder, name).relative_to(root).as_posix())
    return out


@pytest.fixture()
def layout(tmp_path: Path) -> tuple[Path, Path]:
    """``outer/parent/dest`` with a victim file and a secret tour in ``parent``; the archives live elsewhere."""
    dest = tmp_path / "outer" / "parent" / "dest"
    dest.mkdir(parents=True)
    (dest.parent / "victim.txt").write_text("original")
    (dest.parent / "secret.jsonl").write_bytes(SECRET)
    (tmp_path / "in").mkdir()
    return tmp_path / "outer", dest


BEFORE = {"parent", "parent/dest", "parent/victim.txt", "parent/secret.jsonl"}


def _assert_untouched(outer: Path) -> None:
    assert _tree(outer) == BEFORE
    assert (outer / "parent" / "victim.txt").read_text() == "original"


ZIP_CASES = [
    ("chain", ZIP_CHAIN, "d", "."),
    ("chain_deeper", ZIP_CHAIN_DEEPER, "d", "."),
    ("tour_outside", ZIP_TOUR_OUTSIDE, "tour/tour.jsonl", "../d/l/secret.jsonl"),
]


@pytest.mark.parametrize(("members", "member", "target"), [c[1:] for c in ZIP_CASES], ids=[c[0] for c in ZIP_CASES])
def test_zip_link_chains_are_refused(layout: tuple[Path, Path], members, member: str, target: str) -> None:
    outer, dest = layout
    z = _zip(dest.parents[2] / "in" / "chain.zip", members)
    expected = f"{z}: {member}: is a symbolic link (to {target!r}); {REFUSED}"
    err = _refusal(lambda: extract_archive(z, dest))
    _assert_untouched(outer)
    assert _tree(dest) == set()
    assert err == expected
    # The tour reader's door refuses it the same way, so the secret is never read as the tour.
    assert _refusal(lambda: list(open_events(z, extract_dir=dest))) == expected
    _assert_untouched(outer)


@pytest.mark.parametrize("mode", ["w", "w:gz"])
def test_tar_link_chain_past_path_max_is_refused(layout: tuple[Path, Path], mode: str) -> None:
    outer, dest = layout
    suffix = ".tar" if mode == "w" else ".tar.gz"
    t, comp = _path_max_tar(dest.parents[2] / "in" / f"long{suffix}", len(str(dest)), mode=mode)
    err = _refusal(lambda: extract_archive(t, dest))
    _assert_untouched(outer)
    assert _tree(dest) == set()
    assert err == f"{t}: a: is a symbolic link (to {_shown(comp)!r}); {REFUSED}"


def test_hard_link_alone_is_refused(layout: tuple[Path, Path]) -> None:
    outer, dest = layout
    t = dest.parents[2] / "in" / "hard.tar"
    with tarfile.open(t, "w") as tf:
        info = tarfile.TarInfo("tour/tour.jsonl")
        info.size = len(ODOM)
        tf.addfile(info, io.BytesIO(ODOM))
        link = tarfile.TarInfo("tour/copy.jsonl")
        link.type, link.linkname = tarfile.LNKTYPE, "tour/tour.jsonl"
        tf.addfile(link)
    err = _refusal(lambda: extract_archive(t, dest))
    _assert_untouched(outer)
    assert err == f"{t}: tour/copy.jsonl: is a hard link (to 'tour/tour.jsonl'); {REFUSED}"


# Through a real server: both routes that unpack an upload, with the server's temp folder inside the test's tree.


@pytest.fixture()
def served(tmp_path: Path) -> Iterator[tuple[ServerProcess, Path, Path]]:
    """A real server whose temp folder is ``outer/p/t`` (so an escape lands in ``outer``), with a victim file in
    ``outer/p``. ``outer`` is a short path under /tmp: multiprocessing puts its AF_UNIX sockets (108 bytes at
    most) in the server's temp folder."""
    outer = Path(tempfile.mkdtemp(prefix="semmap-esc-", dir="/tmp"))
    tmpdir = outer / "p" / "t"
    tmpdir.mkdir(parents=True)
    (outer / "p" / "victim.txt").write_text("original")
    (tmp_path / "in").mkdir()
    server = ServerProcess(tmp_path / "data", env={"TMPDIR": str(tmpdir)})
    try:
        yield server, outer, tmpdir
    finally:
        server.stop()
        shutil.rmtree(outer, ignore_errors=True)


def _assert_server_untouched(outer: Path) -> None:
    # Only the temp folder itself (and multiprocessing's own pymp-* socket folders inside it) may be there.
    left = {p for p in _tree(outer) if not p.startswith("p/t/pymp-")}
    assert left == {"p", "p/t", "p/victim.txt"}
    assert (outer / "p" / "victim.txt").read_text() == "original"


def _payloads(tmp_path: Path, tmpdir: Path, prefix: str) -> list[tuple[str, bytes, str]]:
    """(upload name, bytes, the job's expected error) of each payload; ``prefix`` is the job's temp folder prefix."""
    zips = [(f"{case}.zip", _zip(tmp_path / f"{case}.zip", members).read_bytes(), f"{member}: is a symbolic link "
             f"(to {target!r}); {REFUSED}") for case, members, member, target in ZIP_CASES]  # fmt: skip
    # tempfile's folder names: the prefix and 8 random characters.
    t, comp = _path_max_tar(tmp_path / "long.tar", len(str(tmpdir / prefix)) + 9)
    return [*zips, ("long.tar", t.read_bytes(), f"a: is a symbolic link (to {_shown(comp)!r}); {REFUSED}")]


def test_log_upload_of_a_link_archive_fails_naming_the_upload_and_member(tmp_path: Path, served) -> None:  # type: ignore[no-untyped-def]
    server, outer, tmpdir = served
    c = server.client()
    for name, data, reason in _payloads(tmp_path / "in", tmpdir, "semmap-log-"):
        sid = c.post("/api/sessions", json={"particles": 1}).json()["id"]
        r = c.post(f"/api/sessions/{sid}/log", files={"file": (name, data)})
        assert r.status_code == 202, r.text
        row = wait_for_job(c, r.json()["job"], timeout_s=300)
        _assert_server_untouched(outer)
        assert (row["state"], row["error"]) == ("failed", f"{name}: {reason}")
        assert c.get(f"/api/sessions/{sid}").json()["events"] == 0


def test_community_upload_of_a_link_archive_fails_naming_the_upload_and_member(tmp_path: Path, served) -> None:  # type: ignore[no-untyped-def]
    server, outer, tmpdir = served
    c = server.client()
    for name, data, reason in _payloads(tmp_path / "in", tmpdir, "semmap-route-"):
        r = c.post("/api/jobs/communities", files={"file": (name, data)})
        assert r.status_code == 202, r.text
        row = wait_for_job(c, r.json()["job"], timeout_s=300)
        _assert_server_untouched(outer)
        assert (row["state"], row["error"]) == ("failed", f"{name}: {reason}")
