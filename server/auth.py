"""Token auth: the bearer token, login sessions (the page's cookie), and short-lived signed tickets.

The token is ``$SEMMAP_TOKEN``, or generated at first start, stored in the data folder (mode
0600) and printed once. Logging in with it gives a random session id as the cookie, never the
token itself; the server keeps the id's hash (SQLite, so a login survives a restart) and logout
deletes it. Tickets (``?ticket=``) are for URLs a browser cannot add a header to (server-sent
events, the viewer); each is an HMAC of its scope and expiry under a key derived from the token,
so they survive a restart and die with a token change, as logins do.
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import os
import re
import secrets
import sqlite3
import sys
import threading
import time
from pathlib import Path

COOKIE_NAME = "semmap_session"
TOKEN_FILE = "token"
#: A ticket as :meth:`TicketSigner.issue` writes it: ASCII digits (at most 12), a dot, 24 url-safe base64 chars.
_TICKET = re.compile(r"[0-9]{1,12}\.[A-Za-z0-9_-]{24}")


def load_or_create_token(data_dir: Path, configured: str | None) -> str:
    """The configured token, else the stored one, else a new one (stored, printed once to stderr)."""
    if configured:
        return configured
    path = data_dir / TOKEN_FILE
    if path.is_file():
        return path.read_text().strip()
    data_dir.mkdir(mode=0o700, parents=True, exist_ok=True)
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
        # Strictly the issued shape: str.isdigit() also passes "²" or a 5,000-digit stamp, which int() refuses,
        # and compare_digest() raises on non-ASCII text.
        if _TICKET.fullmatch(ticket) is None:
            return "ticket: malformed"
        stamp, _, mac = ticket.partition(".")
        expires = int(stamp)
        if not hmac.compare_digest(mac, self._mac(scope, expires)):
            return "ticket: not valid for this URL"
        if expires < (now if now is not None else time.time()):
            return "ticket: expired"
        return None


def _fingerprint(token: str) -> str:
    return hashlib.sha256(b"semmap-login\0" + token.encode()).hexdigest()


class LoginSessions:
    """Login cookies: a random id per login, kept as its SHA-256 with an expiry in the ``logins`` table.

    A login is valid until it expires, its cookie is logged out, or the token changes (each row names the
    token it was granted under). Reads are served from memory; writes go to SQLite at once."""

    def __init__(self, db_path: Path, *, token: str, lifetime: float) -> None:
        self.lifetime = lifetime
        self._token = _fingerprint(token)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(db_path, check_same_thread=False, isolation_level=None, timeout=30)
        self._db.execute("CREATE TABLE IF NOT EXISTS logins (id TEXT PRIMARY KEY, token TEXT NOT NULL, expires REAL NOT NULL)")
        self._db.execute("DELETE FROM logins WHERE token != ? OR expires < ?", (self._token, time.time()))
        rows = self._db.execute("SELECT id, expires FROM logins").fetchall()
        self._live: dict[str, float] = {str(i): float(e) for i, e in rows}

    @staticmethod
    def _key(session_id: str) -> str:
        return hashlib.sha256(session_id.encode("utf-8", "surrogatepass")).hexdigest()

    def create(self, *, now: float | None = None) -> str:
        """A new session id (the cookie's value)."""
        session_id = secrets.token_urlsafe(32)
        expires = (now if now is not None else time.time()) + self.lifetime
        with self._lock:
            # Expired logins go at the next login: the table holds no more than the live ones and a day's worth.
            self._db.execute("DELETE FROM logins WHERE expires < ?", (expires - self.lifetime,))
            self._live = {k: e for k, e in self._live.items() if e >= expires - self.lifetime}
            self._db.execute("INSERT INTO logins VALUES (?, ?, ?)", (self._key(session_id), self._token, expires))
            self._live[self._key(session_id)] = expires
        return session_id

    def valid(self, session_id: str | None, *, now: float | None = None) -> bool:
        if not session_id:
            return False
        expires = self._live.get(self._key(session_id))
        return expires is not None and expires >= (now if now is not None else time.time())

    def revoke(self, session_id: str | None) -> None:
        """Logout: the cookie no longer works, here or after a restart."""
        if not session_id:
            return
        key = self._key(session_id)
        with self._lock:
            self._live.pop(key, None)
            self._db.execute("DELETE FROM logins WHERE id = ?", (key,))

    def close(self) -> None:
        with self._lock:
            self._db.close()
