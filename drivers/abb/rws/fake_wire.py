"""What the fake controller's jobs pass each other: one request, one refusal, one reply,
and the reply's body rendered as the dialect writes it.

RWS 1.0 answers XHTML by default and JSON with `json=1` (RWS 1.0 manual 3HAC050973,
"Common URL parameters": "json=1 Returns the resource as JSON instead as the default XML
format"); RWS 2.0 answers `application/hal+json;v=2.0`. Both carry the same resources: a
list of states, each with `_type` and `_title`, under a base link.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from html import escape
from typing import Any

# Controller-style return codes in error bodies (the fake's own; real codes vary, except
# RMMP_NO_REQUEST, the poll's code in the RWS 1.0 manual's "Poll for RMMP grant status").
CODE_NOT_FOUND = -1073445859
CODE_BAD_VALUE = -1073445857
CODE_NO_MASTERSHIP = -1073445876
CODE_MOTORS_OFF = -1073442816
CODE_BUSY = -1073445865
CODE_NO_RMMP = -1073445871
RMMP_NO_REQUEST = -1073445870

XHTML = "application/xhtml+xml"
JSON_RW6 = "application/json"
JSON_RW7 = "application/hal+json;v=2.0"


@dataclass(frozen=True)
class FakeRequest:
    """One authenticated request, as a route handler sees it."""

    method: str
    path: str
    params: dict[str, str]  # the query
    form: dict[str, str]  # the url-encoded body (POST only)
    body: bytes  # the raw body (a file on PUT)
    session: str  # the session token


class HttpError(Exception):
    """A refusal: HTTP status, one-line message, controller return code."""

    def __init__(self, status: int, msg: str, code: int | None = None) -> None:
        super().__init__(msg)
        self.status, self.msg, self.code = status, msg, code


@dataclass(frozen=True)
class Resources:
    """A reply body: `states` (dicts of strings, `_type` and `_title` first) under `base`;
    `kind` is RWS 1.0's `_embedded._type` ("ms", "rap", "pnl", ...)."""

    base: str
    kind: str
    states: list[dict[str, str]] = field(default_factory=list)


@dataclass(frozen=True)
class RawBody:
    """A reply that is a file's bytes (fileservice GET)."""

    data: bytes
    content_type: str = "text/plain"


Body = Resources | RawBody | None


def state(type_: str, title: str, **fields: str) -> dict[str, str]:
    """One resource state: `_type`, `_title`, then its fields."""
    return {"_type": type_, "_title": title, **fields}


def render(dialect: str, url: str, body: Resources, *, xhtml: bool) -> tuple[str, bytes]:
    """(content type, bytes) of `body` in `dialect` ("rw6"/"rw7"); RW6 XHTML if `xhtml`."""
    links = {"base": {"href": f"{url}{body.base}"}}
    if dialect == "rw7":
        return JSON_RW7, json.dumps({"_links": links, "state": body.states}).encode()
    if not xhtml:
        doc = {"_links": links, "_embedded": {"_type": body.kind, "_state": body.states}}
        return JSON_RW6, json.dumps(doc).encode()
    return XHTML, _xhtml(body.kind, f"{url}{body.base}", body.states).encode()


def render_error(dialect: str, err: HttpError, *, xhtml: bool) -> tuple[str, bytes]:
    """An error body: RWS 1.0 `_embedded.status` (or the XHTML `status` div), RWS 2.0
    `status`, each with the return code and the message."""
    status = {"code": err.code if err.code is not None else -1, "msg": err.msg}
    if dialect == "rw7":
        return JSON_RW7, json.dumps({"status": status}).encode()
    if not xhtml:
        return JSON_RW6, json.dumps({"_embedded": {"_type": "status", "status": status}}).encode()
    spans = "".join(f'<span class="{k}">{escape(str(v))}</span>' for k, v in status.items())
    page = (f'<?xml version="1.0" encoding="utf-8"?>\n<html xmlns="http://www.w3.org/1999/xhtml">'
            f'<head><title>Error</title></head><body><div class="status">{spans}</div>'
            f"</body></html>")
    return XHTML, page.encode()


def _xhtml(title: str, base: str, states: list[dict[str, Any]]) -> str:
    """The RWS 1.0 XHTML representation: each state an `li` whose class is its `_type` and
    title its `_title`, each field a `span` of that class (the manual's example replies)."""
    items = []
    for st in states:
        spans = "".join(f'<span class="{escape(k)}">{escape(str(v))}</span>'
                        for k, v in st.items() if not k.startswith("_"))
        items.append(f'<li class="{escape(st.get("_type", ""))}" '
                     f'title="{escape(st.get("_title", ""))}">{spans}</li>')
    return (f'<?xml version="1.0" encoding="utf-8"?>\n<html xmlns="http://www.w3.org/1999/xhtml">'
            f'<head><title>{escape(title)}</title><base href="{escape(base)}"/></head><body>'
            f'<div class="state"><a href="" rel="self"/><ul>{"".join(items)}</ul></div>'
            f"</body></html>")
