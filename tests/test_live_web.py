"""The map page's live view over server-sent events (web/live.py), through FastAPI's
TestClient: a flight's live feed as ``sprayplan fly`` writes it (live/feed.py), streamed
line by line, resumed after a reconnection, followed while it grows, and restarted when a
new flight replaces the file."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("fastapi")
from fastapi.testclient import TestClient

from sprayplan.live.feed import FORMAT, LiveFeed
from sprayplan.mission import Mission
from sprayplan.web import create_app


@pytest.fixture(scope="module")
def app(tmp_path_factory: pytest.TempPathFactory) -> Any:
    return create_app(tmp_path_factory.mktemp("liveweb") / "web.db", workers=1)


@pytest.fixture()
def client(app: Any, tmp_path: Path) -> Any:
    app.state.live_feed = tmp_path / "live.jsonl"
    with TestClient(app) as c:
        yield c
    app.state.live_feed = None


def _mission() -> Mission:
    return Mission.build([0, 0, 0], [[10, 0, 2], [0, 12, 3], [-5, 4, 1]], drones=2, speed=2.0)


def _events(text: str) -> list[dict[str, Any]]:
    """Parse an event stream into [{id, event, data}] (comments and retry lines left out)."""
    out = []
    for block in text.split("\n\n"):
        ev: dict[str, Any] = {}
        for line in block.splitlines():
            key, _, value = line.partition(": ")
            if key in ("id", "event"):
                ev[key] = value
            elif key == "data":
                ev["data"] = json.loads(value)
        if "event" in ev:
            out.append(ev)
    return out


def _fly_feed(path: Path) -> LiveFeed:
    feed = LiveFeed(path, _mission(), every=0.0)
    feed.position(1.0, 0, np.array([1.0, 2.0, 3.0]), "air", 97)
    feed.write({"type": "spray", "t": 4.0, "drone": 0, "target": 0, "start": 2.0, "end": 4.0})
    feed.write({"type": "event", "kind": "fail", "t": 5.0, "drone": 1,
                "message": "drone 2 out: crash"})
    feed.write({"type": "replan", "t": 5.0, "unserved": [],
                "plans": [{"drone": 0, "first": [1, 2], "sorties": []}]})
    return feed


def test_no_feed_is_a_404_with_a_hint(app: Any) -> None:
    app.state.live_feed = None
    with TestClient(app) as c:
        assert c.get("/api/live").json() == {"feed": None, "started": False}
        r = c.get("/api/live/events")
        assert r.status_code == 404 and "--live" in r.json()["detail"]


def test_a_written_feed_streams_line_by_line(client: Any, app: Any) -> None:
    path = app.state.live_feed
    assert client.get("/api/live").json() == {"feed": "live.jsonl", "started": False}
    feed = _fly_feed(path)
    feed.close({"t": 9.0, "ok": True, "summary": "3/3 sprayed"})
    assert client.get("/api/live").json()["started"] is True
    r = client.get("/api/live/events", params={"follow": "false"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/event-stream")
    evs = _events(r.text)
    assert [e["event"] for e in evs] == ["start", "position", "spray", "event", "replan", "end"]
    start = evs[0]["data"]
    assert start["format"] == FORMAT and start["drones"] == 2
    assert start["targets"] == [[10, 0, 2], [0, 12, 3], [-5, 4, 1]] and start["ids"] == ["1", "2", "3"]
    assert evs[1]["data"]["p"] == [1.0, 2.0, 3.0] and evs[1]["data"]["battery"] == 97
    ino = path.stat().st_ino
    assert [e["id"] for e in evs] == [f"{ino}:{i}" for i in range(1, 7)]
    # a browser that reconnects after the spray gets what came next, nothing twice
    again = _events(client.get("/api/live/events", params={"follow": "false"},
                               headers={"Last-Event-ID": f"{ino}:3"}).text)
    assert [e["event"] for e in again] == ["event", "replan", "end"]
    # the same position in a file that was since replaced (a new flight): start over
    other = _events(client.get("/api/live/events", params={"follow": "false"},
                               headers={"Last-Event-ID": f"{ino + 1}:3"}).text)
    assert [e["event"] for e in other][:2] == ["reset", "start"] and len(other) == 7


def test_a_growing_feed_is_followed_to_its_end(client: Any, app: Any) -> None:
    path = app.state.live_feed
    feed = LiveFeed(path, _mission(), every=0.0)

    def fly() -> None:
        for i in range(3):
            time.sleep(0.3)
            feed.position(float(i), 1, np.array([i, i, 5.0]), "air", 90 - i)
        feed.close()
        with open(path, "a") as fh:  # half a line, then its rest: sent once whole
            fh.write('{"type": "spray", "t": 3, "drone": 1, ')
            fh.flush()
            time.sleep(0.3)
            fh.write('"target": 2, "start": 1, "end": 3}\n{"type": "end", "t": 4}\n')

    th = threading.Thread(target=fly)
    th.start()
    # (TestClient hands over the body when the stream ends: follow to the end line)
    buf = client.get("/api/live/events", params={"follow": "false", "wait": 10}).text
    th.join()
    got = [e["event"] for e in _events(buf)]
    assert got == ["start", "position", "position", "position", "spray", "end"]
    evs = _events(buf)
    assert [e["data"]["p"][0] for e in evs if e["event"] == "position"] == [0, 1, 2]
    assert evs[4]["data"]["target"] == 2
