"""What the web tests share: the page's request header, uploads and job waits through a
TestClient, and ``sprayplan serve`` run as a subprocess on a free loopback port."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from fastapi.testclient import TestClient

TERMINAL = ("done", "failed", "cancelled")
CSRF = {"X-Sprayplan": "1"}  # what the page sends on every request


def upload(client: TestClient, text: str, name: str = "trees.csv", **form: Any) -> Any:
    """POST a target file to /api/missions/upload with the form fields ``form``."""
    data = {k: str(v) for k, v in form.items()}
    return client.post("/api/missions/upload", files={"file": (name, text, "text/csv")}, data=data)


def wait_job(client: TestClient, job_id: int, limit: float = 120.0) -> dict[str, Any]:
    """The job once it has ended (done, failed or cancelled)."""
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        job = client.get(f"/api/jobs/{job_id}").json()
        if job["status"] in TERMINAL:
            return job
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def served(tmp: Path, *extra: str) -> Iterator[str]:
    """``sprayplan serve`` (this checkout's code, one worker, its database in ``tmp``, then
    ``extra`` options) on a free loopback port: its URL once /api/health answers; stopped
    on exit."""
    import httpx

    port = free_port()
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[1] / "src")
    env["PYTHONPATH"] = os.pathsep.join([src, env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    log = open(tmp / "server.log", "w+")
    proc = subprocess.Popen(
        [sys.executable, "-m", "sprayplan.cli", "serve", "--port", str(port),
         "--db", str(tmp / "web.db"), "--workers", "1", "--quiet", *extra],
        stdout=log, stderr=subprocess.STDOUT, env=env,
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while True:
        try:
            if httpx.get(url + "/api/health", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            log.seek(0)
            text = log.read()
            proc.kill()
            log.close()
            pytest.fail(f"sprayplan serve did not start: {text}")
        time.sleep(0.1)
    try:
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()
