"""Unit tests of :mod:`ground.web_access`: who may use the web view."""

from __future__ import annotations

import pytest

from ground.web_access import COOKIE, Access, is_loopback


@pytest.mark.parametrize(
    ("host", "loopback"),
    [
        ("127.0.0.1", True),
        ("127.8.9.10", True),
        ("::1", True),
        ("[::1]", True),
        ("localhost", True),
        ("0.0.0.0", False),  # every address of the machine
        ("::", False),
        ("192.0.2.1", False),
        ("example.org", False),
    ],
)
def test_what_counts_as_loopback(host: str, loopback: bool) -> None:
    assert is_loopback(host) is loopback


def test_loopback_needs_no_token_and_elsewhere_a_random_one() -> None:
    assert not Access("127.0.0.1").required
    assert Access("127.0.0.1").check("/", {}).status == 0
    a, b = Access("0.0.0.0"), Access("0.0.0.0")
    assert a.required and a.token != b.token and len(a.token or "") >= 32
    assert a.url_suffix() == f"?token={a.token}"


def test_requests_without_or_with_another_token_are_refused() -> None:
    access = Access("192.0.2.1", token="s3cret-token")
    no = access.check("/app.js", {})
    assert no.status == 401 and "needs its access token" in no.reason
    assert access.check("/?token=other", {}).status == 403
    assert access.check("/ws", {"authorization": "Bearer other"}).status == 403
    assert access.check("/ws", {"cookie": f"{COOKIE}=other"}).status == 403
    assert access.check("/", {"cookie": "garbage;;=\x00"}).status == 401


def test_the_token_by_query_header_or_cookie_and_the_cookie_it_sets() -> None:
    access = Access("127.0.0.1", token="s3cret-token")  # given: required on loopback too
    by_query = access.check("/?token=s3cret-token", {})
    assert by_query.status == 0
    assert by_query.set_cookie == f"{COOKIE}=s3cret-token; Path=/; HttpOnly; SameSite=Strict"
    by_header = access.check("/app.js", {"authorization": "Bearer s3cret-token"})
    assert by_header.status == 0 and by_header.set_cookie is None
    by_cookie = access.check("/ws", {"cookie": f"a=1; {COOKIE}=s3cret-token"})
    assert by_cookie.status == 0
