"""curl as an examiner: one request, its status, headers and body."""

from __future__ import annotations

import json
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

needs_curl = pytest.mark.skipif(shutil.which("curl") is None, reason="curl not installed")


@dataclass(frozen=True)
class Answer:
    status: int
    headers: dict[str, str]  # lower-case names
    body: bytes

    def json(self) -> Any:
        return json.loads(self.body)


def curl(tmp: Path, url: str, *args: str) -> Answer:
    """`curl -s ARGS URL`; the status, the last response's headers and the body."""
    head, body = tmp / "curl.head", tmp / "curl.body"
    done = subprocess.run(["curl", "-s", "-D", str(head), "-o", str(body), "-w", "%{http_code}",
                           *args, url], capture_output=True, text=True, timeout=20)
    assert done.returncode == 0, f"curl failed ({done.returncode}): {done.stderr}"
    blocks = head.read_text("latin-1").replace("\r\n", "\n").strip().split("\n\n")
    headers = {}
    for line in blocks[-1].splitlines()[1:]:
        name, _, value = line.partition(":")
        headers[name.strip().lower()] = value.strip()
    return Answer(int(done.stdout), headers, body.read_bytes())
