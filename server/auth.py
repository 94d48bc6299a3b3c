"""Token auth: the bearer token, the login cookie, and short-lived signed tickets.

The token is ``$SEMMAP_TOKEN``, or generated at first start, stored in the data folder (mode
0600) and printed once. Tickets (``?ticket=``) are for URLs a browser cannot add a header to
(server-sent events, the viewer); each is an HMAC of its scope and expiry under a key derived
from the token, so they survive a restart and die with a token change.
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import os
import secrets
import sys
import time
from pathlib import Path

COOKIE_NAME = "semmap_token"
TOKEN_FILE = "token"


def load_or_create_token(data_dir: Path, configured: str | None) -> str:
    """The configured token, else the stored one, else a new one (stored, printed once to stderr)."""
    if configured:
        return configured
    path = data_dir / TOKEN_FILE
    if path.is_file():
        return path.read_text().strip()
    data_dir.mkdir(parents=True, exist_ok=True)
    token = secrets.token_urlsafe(32)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(token + "\n")
    print(f"semmap: generated API token (stored in {path}): {token}", file=sys.stderr, flush=True)
    return token


def tokens_equal(given: str | None, token: str) -> bool:
    return given is not None and hmac.compare_digest(given.encode(), token.encode())


class TicketSigner:
    """Signs ``scope`` strings (``"job:<id>"``, ``"viewer:<session>"``) with an expiry."""

    def __init__(self, token: str, *, lifetime: float) -> None:
        self._key = hashlib.sha256(b"semmap-ticket\0" + token.encode()).digest()
        self.lifetime = lifetime

    def _mac(self, scope: str, expires: int) -> str:
        mac = hmac.new(self._key, f"{scope}\n{expires}".encode(), hashlib.sha256).digest()
        return base64.urlsafe_b64encode(mac[:18]).decode()

    def issue(self, scope: str, *, now: float | None = None) -> tuple[str, int]:
        """A ticket for ``scope`` and its expiry (Unix seconds)."""
        expires = int((now if now is not None else time.time()) + self.lifetime)
        return f"{expires}.{self._mac(scope, expires)}", expires

    def check(self, ticket: str, scope: str, *, now: float | None = None) -> str | None:
        """None when valid, else why not (for the 401 message)."""
        stamp, _, mac = ticket.partition(".")
        if not stamp.isdigit() or not mac:
            return "ticket: malformed"
        expires = int(stamp)
        if not hmac.compare_digest(mac, self._mac(scope, expires)):
            return "ticket: not valid for this URL"
        if expires < (now if now is not None else time.time()):
            return "ticket: expired"
        return None
