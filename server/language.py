"""The narration parser, when the library has one (``mapping.language.parse_utterance``)."""

from __future__ import annotations

import importlib
from typing import Any


def parse_text(text: str) -> tuple[dict[str, Any] | None, str | None]:
    """``(parse, reason)``: the parser's ``model_dump()``, or None and why there is no parse."""
    try:
        module = importlib.import_module("mapping.language")
        parse_utterance = getattr(module, "parse_utterance")
    except (ImportError, AttributeError):
        return None, "parser: mapping.language.parse_utterance is not available yet; the utterance was stored"
    try:
        result = parse_utterance(text)
    except (ValueError, LookupError) as exc:
        return None, f"text: {exc}"
    if result is None:
        return None, "text: not understood"
    dump = result.model_dump(mode="json") if hasattr(result, "model_dump") else dict(result)
    reason = dump.get("reason") or dump.get("rejection") if isinstance(dump, dict) else None
    return dump, reason if isinstance(reason, str) and reason else None
