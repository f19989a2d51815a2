"""Who may use the web view: loopback is this machine's; any other address needs a token.

The page can arm the vehicle, so a web view bound to an address other machines can reach
(``--web-host`` not in 127.0.0.0/8 or ``::1``) answers only requests that carry its access
token: a random one unless ``--web-token`` gives it. The URL the view prints carries it
(``/?token=...``); a page fetched with a good token also gets it as a cookie
(``hytrack_token``, ``HttpOnly``, ``SameSite=Strict``), so the files the page loads and its
WebSocket carry it without being told. A program may send it as ``Authorization: Bearer``.

A request without a token is answered 401, one with another token 403, each with a line that
says what is missing. Pure: the request's path and headers in, a decision out; the server
(:mod:`ground.web`) answers.
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
from dataclasses import dataclass
from http.cookies import CookieError, SimpleCookie
from urllib.parse import parse_qs, urlsplit

__all__ = ["COOKIE", "Access", "is_loopback"]

COOKIE = "hytrack_token"
TOKEN_BYTES = 24
"""Random bytes of a generated token (32 URL-safe characters)."""


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or ``localhost``) is this machine only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class Decision:
    """What to answer: ``status`` 0 lets the request through."""

    status: int
    reason: str = ""
    set_cookie: str | None = None
    """A ``Set-Cookie`` value for the response (the token, after a good ``?token=``)."""


ALLOW = Decision(0)


class Access:
    """The access rule of one web view.

    Parameters
    ----------
    web_host
        The address the view is bound to.
    token
        ``--web-token``: required on any address when given; None: a random token when
        ``web_host`` is not loopback, no token on loopback.
    """

    def __init__(self, web_host: str, token: str | None = None) -> None:
        if token is None and not is_loopback(web_host):
            token = secrets.token_urlsafe(TOKEN_BYTES)
        self.token = token

    @property
    def required(self) -> bool:
        return self.token is not None

    def url_suffix(self) -> str:
        """What the printed URL carries after ``/``: ``?token=...`` or nothing."""
        return "" if self.token is None else f"?token={self.token}"

    def check(self, path: str, headers: dict[str, str]) -> Decision:
        """Decide on a request for ``path`` (with its query) with ``headers`` (names in
        lower case)."""
        if self.token is None:
            return ALLOW
        given = _token_of(path, headers)
        if given is None:
            return Decision(
                401,
                "this web view is served beyond this machine and needs its access token: open"
                " the URL hytrack ground printed (it ends with ?token=...)\n",
            )
        if not hmac.compare_digest(given.encode(), self.token.encode()):
            return Decision(403, "wrong access token for this web view\n")
        in_query = "token" in parse_qs(urlsplit(path).query)
        cookie = f"{COOKIE}={self.token}; Path=/; HttpOnly; SameSite=Strict"
        return Decision(0, set_cookie=cookie if in_query else None)


def _token_of(path: str, headers: dict[str, str]) -> str | None:
    """The token a request carries: ``?token=``, then ``Authorization: Bearer``, then the
    cookie; None if none."""
    query = parse_qs(urlsplit(path).query).get("token")
    if query:
        return query[0]
    auth = headers.get("authorization", "")
    if auth[:7].lower() == "bearer ":
        return auth[7:].strip()
    raw = headers.get("cookie")
    if raw:
        cookies: SimpleCookie = SimpleCookie()
        try:
            cookies.load(raw)
        except CookieError:
            return None
        if COOKIE in cookies:
            return cookies[COOKIE].value
    return None
