"""Caps on what one input may hold, in one place (docs/io.md, Limits), and the bounded line reader.

Every route into the library (the REST event batches, utterances, uploaded logs, session import,
``semmap map``/``validate``) goes through the event models of :mod:`mapping.events` and the readers of
:mod:`mapping.io`, which enforce these; the server's own request models import the same numbers.
Each cap is far above what a real tour holds, so it only refuses inputs no sensor produces.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import IO, AnyStr

from mapping.errors import InputError

#: Characters of one utterance (the ``/utterances`` route, ``utterance`` events of every reader).
MAX_UTTERANCE_CHARS = 2000

#: Largest accepted event time, either way: 2200-01-01T00:00:00Z in Unix seconds. Logs carry Unix stamps
#: (CARMEN IPC stamps, ROS header stamps: about 1.0e9 to 1.8e9 today) or seconds from the tour's start, and
#: some real logs hold a few negative ones (the Radish freiburg-079/101 "corrected" logs have ODOM stamps of
#: -0.96 and -2.88 s), so the bound is on the magnitude. A larger ``t`` is a corrupt stamp, and accepting it
#: would put every later event "back in time".
MAX_T = 7_258_118_400.0
MIN_T = -MAX_T

#: Ranges of one scan. Planar lasers give 181 to a few thousand beams per scan (SICK LMS: 181-721,
#: Hokuyo UTM-30LX: 1081, 360-degree lidars at 0.1 degree: 3600); 100,000 leaves a margin of more
#: than 25x for any planar sensor while bounding one scan at 0.8 MB of float64.
MAX_RANGES_PER_SCAN = 100_000

#: Bytes of one text line (tour.jsonl, CARMEN, trajectories). The longest legal line is a scan of
#: :data:`MAX_RANGES_PER_SCAN` ranges of up to 24 characters each plus a comma (2.5 MB) or a FLASER
#: line of as many; 4 MiB holds it, and a line longer than that is read no further.
MAX_LINE_BYTES = 4 * 1024**2

#: Absolute cap on the unpacked size of one archive.
MAX_UNPACKED_BYTES = 4 * 1024**3
#: Unpacked size of an archive relative to its own size (a zip bomb expands far more). Tour logs of
#: numbers deflate about 3-10x and PNG frames not at all; 200x is a wide margin over both.
MAX_UNPACK_RATIO = 200
#: Any archive may unpack to this much, whatever its own size (a tiny archive of repetitive text).
MIN_UNPACKED_CAP = 64 * 1024**2
#: Parts of one archive member's path (real tours: ``tour/images/x.png``, 3); a deeper tree is refused
#: before it makes recursive clean-up (``shutil.rmtree``) fail and leave the folder behind.
MAX_MEMBER_PARTS = 32


def unpacked_cap(archive_bytes: int, *, max_bytes: int = MAX_UNPACKED_BYTES) -> int:
    """Bytes an archive of ``archive_bytes`` may unpack to: ``MAX_UNPACK_RATIO`` times its size, at least
    :data:`MIN_UNPACKED_CAP`, at most ``max_bytes``."""
    return min(max_bytes, max(MIN_UNPACKED_CAP, MAX_UNPACK_RATIO * archive_bytes))


def bounded_lines(
    fh: IO[AnyStr], *, where: str, errors: list[InputError] | None = None, limit: int = MAX_LINE_BYTES
) -> Iterator[tuple[int, AnyStr]]:
    """``(line number, line)`` of a text or binary file, never holding more than ``limit`` + 1 units of a line.

    A longer line is ``where:N: line longer than LIMIT bytes``: raised (``errors=None``), or collected and skipped
    (its rest is read in bounded pieces and dropped). For text files opened with a one-byte encoding a unit is a byte.
    """
    lineno = 0
    while True:
        data = fh.readline(limit + 1)
        if not data:
            return
        lineno += 1
        if len(data) > limit and not _ends_line(data):
            err = InputError(where, lineno, "", f"line longer than {limit} bytes")
            if errors is None:
                raise err
            errors.append(err)
            while data and not _ends_line(data):
                data = fh.readline(limit + 1)
            continue
        yield lineno, data


def _ends_line(data: str | bytes) -> bool:
    return data.endswith(b"\n" if isinstance(data, bytes) else "\n")
