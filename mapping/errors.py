"""The project's own error types: every bad input names its file, line and field."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Location:
    """Where a bad record sits: ``file:line: field``. ``line`` is 1-based; 0 means the whole file."""

    file: str
    line: int = 0
    field: str = ""

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}" if self.line else self.file
        return f"{where}: {self.field}" if self.field else where


class SemmapError(Exception):
    """Base class of every error semmap raises on purpose."""


class InputError(SemmapError):
    """A bad input record, rendered as ``file:line: field: reason``."""

    def __init__(self, file: str | Path, line: int, field: str, reason: str) -> None:
        self.location = Location(str(file), int(line), field)
        self.reason = reason
        super().__init__(f"{self.location}: {reason}")

    @property
    def file(self) -> str:
        return self.location.file

    @property
    def line(self) -> int:
        return self.location.line

    @property
    def field(self) -> str:
        return self.location.field


class InputErrors(SemmapError):
    """Several bad records found by one validation pass (``semmap validate`` prints them all)."""

    def __init__(self, errors: list[InputError]) -> None:
        self.errors = list(errors)
        head = "\n".join(str(e) for e in self.errors[:20])
        more = f"\n... and {len(self.errors) - 20} more" if len(self.errors) > 20 else ""
        super().__init__(head + more)


def raise_or_collect(error: InputError, errors: list[InputError] | None) -> None:
    """The readers' two modes: fail-fast (``errors is None``: raise) or collect-all (append and go on)."""
    if errors is None:
        raise error
    errors.append(error)
