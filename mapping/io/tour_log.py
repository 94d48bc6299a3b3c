"""Read a tour folder (``tour.jsonl`` + optional ``images/``) into typed events.

Contract: ``shared/spec/tour-log.md``. Two modes, chosen by ``errors``:

* fail-fast (``errors=None``): the first bad record raises :class:`InputError`
  (``file:line: field: reason``); every event yielded before it stays valid;
* collect-all (``errors=[]``): each bad record is appended to the list and skipped, and
  reading goes on, so a validator can report every bad line of a file in one pass.

Unknown ``type``s are skipped with an :class:`UnknownEventTypeWarning` (python ``warnings``,
so a library user can filter or escalate them; ``semmap validate`` counts them).
Image events are checked lazily here: the file must exist inside the folder and its header
must identify a PNG or JPEG (Pillow's ``Image.open`` reads only the header); with
``decode_images=True`` (what validation uses) the whole image is decoded too.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Iterator
from pathlib import Path

from mapping.errors import InputError, raise_or_collect
from mapping.events import AnyEvent, CorrectionLog, ImageEvent, Withdrawals, event_from_record
from mapping.io.limits import bounded_lines

TOUR_FILE = "tour.jsonl"


class UnknownEventTypeWarning(UserWarning):
    """A tour line has a ``type`` this version does not know; the line was skipped."""

    def __init__(self, message: str, *, kind: str) -> None:
        super().__init__(message)
        self.kind = kind


def tour_file(path: str | Path) -> Path:
    """``tour.jsonl`` of a tour folder (or the file itself when given one)."""
    p = Path(path)
    return p / TOUR_FILE if p.is_dir() else p


def resolve_image(root: str | Path, file: str, *, where: str, line: int, decode: bool = False) -> Path:
    """The image an ``image`` event names, checked: inside ``root``, existing, a PNG/JPEG header, and (``decode``) decodable.

    Raises :class:`InputError` on field ``file`` otherwise.
    """
    rel = Path(file)
    if rel.is_absolute() or ".." in rel.parts:
        raise InputError(where, line, "file", f"{file!r} is not a path inside the tour folder")
    root_p = Path(root).resolve()
    p = (root_p / rel).resolve()
    # A symlink inside images/ may still point out of the folder.
    if not p.is_relative_to(root_p):
        raise InputError(where, line, "file", f"{file!r} leads outside the tour folder")
    if not p.is_file():
        raise InputError(where, line, "file", f"{file} does not exist")
    decode_image(p, where=where, line=line, name=file, full=decode)
    return p


def decode_image(path: Path, *, where: str, line: int, name: str, full: bool = True) -> tuple[int, int]:
    """Check an image with Pillow: its header (``full=False``) or every pixel; returns ``(width, height)``.

    PNG and JPEG only (the contract's formats).
    """
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            fmt = im.format
            if full:
                im.load()
            size = im.size
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise InputError(where, line, "file", f"{name} does not decode as an image ({_short(exc)})") from None
    if fmt not in {"PNG", "JPEG"}:
        raise InputError(where, line, "file", f"{name} is {fmt}, not PNG or JPEG")
    return size


def _short(exc: Exception) -> str:
    text = str(exc).split("\n")[0]
    # Pillow names the absolute path in some messages; the record already names the file.
    return text.split(" '")[0] if text.startswith("cannot identify image file") else text


def read_tour(
    path: str | Path,
    *,
    errors: list[InputError] | None = None,
    decode_images: bool = False,
    label: str | None = None,
    bad_frames: list[InputError] | None = None,
) -> Iterator[AnyEvent]:
    """Yield the events of a tour folder (or of a ``tour.jsonl`` file) in file order.

    ``t`` must be non-decreasing; blank lines are ignored. See the module docstring for the
    two error modes. ``label`` replaces the file's path in error messages (an archive member).
    With a ``bad_frames`` list, an image event whose file is missing or does not decode is appended
    there (``file:line: file: reason``) and skipped, whatever the error mode.
    """
    file = tour_file(path)
    root = file.parent
    where = label or str(file)
    if not file.is_file():
        raise InputError(where, 0, "", "no tour.jsonl in the tour folder" if Path(path).is_dir() else "does not exist")
    last_t = -math.inf
    last_line = 0
    withdrawals = Withdrawals()
    corrections = CorrectionLog()
    with file.open("rb") as fh:
        for lineno, data in bounded_lines(fh, where=where, errors=errors):
            if not data.strip():
                continue
            try:
                event = _parse_line(_decode(data, where=where, line=lineno), where=where, line=lineno)
                if event is None:
                    continue
                if event.t < last_t:
                    raise InputError(
                        where, lineno, "t", f"time goes backwards ({event.t!r} < {last_t!r} at line {last_line})"
                    )
                if isinstance(event, ImageEvent):
                    try:
                        resolve_image(root, event.file, where=where, line=lineno, decode=decode_images)
                    except InputError as err:
                        if bad_frames is None:
                            raise
                        bad_frames.append(err)
                        continue
                bad = withdrawals.check(event)
                if bad is not None:
                    raise InputError(where, lineno, "utterance", bad)
                bad = corrections.check(event)
                if bad is not None:
                    raise InputError(where, lineno, "correction", bad)
            except InputError as err:
                raise_or_collect(err, errors)
                continue
            last_t, last_line = event.t, lineno
            yield event


def _decode(data: bytes, *, where: str, line: int) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(where, line, "", f"not valid UTF-8 (byte 0x{data[exc.start]:02x} at column {exc.start + 1})") from None


def _parse_line(text: str, *, where: str, line: int) -> AnyEvent | None:
    try:
        record = json.loads(text.rstrip())
    except json.JSONDecodeError as exc:
        raise InputError(where, line, "", f"not valid JSON ({exc.msg} at column {exc.colno})") from None
    event = event_from_record(record, file=where, line=line)
    if event is None:
        kind = record["type"]
        warnings.warn(
            UnknownEventTypeWarning(f"{where}:{line}: type: unknown type {kind!r} skipped", kind=kind),
            stacklevel=3,
        )
    return event
