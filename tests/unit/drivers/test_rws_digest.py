"""Server-side HTTP Digest (RFC 2617 / 7616) as the fake RW6 controller checks it."""

from __future__ import annotations

import re

import httpx
import pytest

from drivers.abb.rws.digest import DigestServer, digest_response, parse_authorization


def test_rfc2617_example_response() -> None:
    """RFC 2617 section 3.5: Mufasa / "Circle Of Life" gives 6629fae4...."""
    response = digest_response(
        "MD5", "Mufasa", "testrealm@host.com", "Circle Of Life", "GET", "/dir/index.html",
        "dcd98b7102dd2f0e8b11d0f600bfb0c093", "00000001", "0a4f113b", "auth",
    )
    assert response == "6629fae49393a05397450978507c4ef1"


def test_rfc7616_sha256_example_response() -> None:
    """RFC 7616 section 3.9.1, SHA-256 variant of the same exchange."""
    response = digest_response(
        "SHA-256", "Mufasa", "http-auth@example.org", "Circle of Life", "GET", "/dir/index.html",
        "7ypf/xlj9XXwfDPEoM4URrv/xwf94BcCAzFZH4GiTo0v", "00000001",
        "f2/wE4q74E6zIJEtWaHKaf5wv/H5QzzpXusqGemxURZJ", "auth",
    )
    assert response == "753927fa0e85d155564e2e272a28d1802ca10daf4496794697cf8db5856cb6c1"


def _answer(server: DigestServer, challenge: str, method: str, uri: str, password: str,
            nc: int = 1, user: str = "Default User") -> str:
    fields = dict(re.findall(r'(\w+)="?([^",]+)"?', challenge.partition(" ")[2]))
    nc_text, cnonce = f"{nc:08x}", "abcdef0123456789"
    response = digest_response(fields["algorithm"], user, fields["realm"], password, method, uri,
                               fields["nonce"], nc_text, cnonce, "auth")
    return (f'Digest username="{user}", realm="{fields["realm"]}", nonce="{fields["nonce"]}", '
            f'uri="{uri}", response="{response}", algorithm={fields["algorithm"]}, qop=auth, '
            f'nc={nc_text}, cnonce="{cnonce}", opaque="{fields["opaque"]}"')


@pytest.fixture
def server() -> DigestServer:
    return DigestServer({"Default User": "robotics"})


def test_correct_answer_is_accepted(server: DigestServer) -> None:
    header = _answer(server, server.challenge(), "GET", "/rw/panel/opmode?json=1", "robotics")
    result = server.verify("GET", "/rw/panel/opmode?json=1", header)
    assert result.ok and result.user == "Default User"


def test_wrong_password_method_or_uri_is_rejected(server: DigestServer) -> None:
    challenge = server.challenge()
    bad_password = _answer(server, challenge, "GET", "/a?json=1", "nope")
    assert not server.verify("GET", "/a?json=1", bad_password).ok
    good = _answer(server, challenge, "GET", "/a?json=1", "robotics")
    assert not server.verify("POST", "/a?json=1", good).ok
    assert server.verify("GET", "/b?json=1", good).reason == "uri does not match the request"


def test_nonce_count_must_increase(server: DigestServer) -> None:
    challenge = server.challenge()
    first = _answer(server, challenge, "GET", "/x", "robotics", nc=1)
    assert server.verify("GET", "/x", first).ok
    assert server.verify("GET", "/x", first).reason == "replayed nonce count"
    assert server.verify("GET", "/x", _answer(server, challenge, "GET", "/x", "robotics", 2)).ok


def test_forgotten_nonce_is_stale_not_wrong(server: DigestServer) -> None:
    header = _answer(server, server.challenge(), "GET", "/x", "robotics")
    server.forget_nonces()
    result = server.verify("GET", "/x", header)
    assert not result.ok and result.stale


def test_challenge_has_what_clients_need(server: DigestServer) -> None:
    challenge = server.challenge(stale=True)
    assert challenge.startswith("Digest ")
    for field in ('realm="validusers@robapi.abb"', 'qop="auth"', "algorithm=MD5", "stale=TRUE"):
        assert field in challenge


def test_httpx_digest_header_verifies(server: DigestServer) -> None:
    """httpx.DigestAuth's real header construction against our verifier (no I/O)."""
    auth = httpx.DigestAuth("Default User", "robotics")
    request = httpx.Request("GET", "http://127.0.0.1/rw/panel/ctrlstate?json=1")
    flow = auth.sync_auth_flow(request)
    first = next(flow)
    assert "Authorization" not in first.headers
    challenge = httpx.Response(401, headers={"WWW-Authenticate": server.challenge()},
                               request=request)
    second = flow.send(challenge)
    header = second.headers["Authorization"]
    assert parse_authorization(header)["uri"] == "/rw/panel/ctrlstate?json=1"
    assert server.verify("GET", "/rw/panel/ctrlstate?json=1", header).ok


def test_non_digest_headers_are_rejected(server: DigestServer) -> None:
    assert parse_authorization("Basic QWxhZGRpbjpvcGVu") is None
    assert not server.verify("GET", "/x", None).ok
    assert not server.verify("GET", "/x", 'Digest username="u"').ok
