"""The map page's live view: a flight's live feed (``sprayplan fly``'s ``live.jsonl``, see
``live/feed.py``) streamed over server-sent events.

``sprayplan serve --live FILE`` sets ``app.state.live_feed``; the file may not exist yet
(the flight not started) and grows while the flight goes on. ``GET /api/live`` says whether
a feed is set; ``GET /api/live/events`` sends each complete line as one event named by its
``type`` (``start``, ``position``, ``spray``, ``event``, ``replan``, ``end``), with the id
``INODE:LINE`` so that a browser that reconnects (``Last-Event-ID``) goes on where it left
off. When the file is replaced (a new flight) a ``reset`` event comes first and the stream
starts again from the new file's first line. The stream keeps following the file after an
``end`` line (another flight may follow) until the client goes away or the server stops;
``?follow=false`` ends it at the ``end`` line, or at the end of the file once nothing has
been added to it for ``wait`` seconds (default 0).
"""

from __future__ import annotations

import asyncio
import json
import os
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Header, HTTPException, Query, Request
from fastapi.responses import StreamingResponse

POLL = 0.2  # seconds between looks at the file
CHUNK = 1 << 20  # bytes read at a time
KEEPALIVE = 15.0  # seconds of silence before a comment line keeps proxies from closing

router = APIRouter(prefix="/api/live", tags=["live"])


def _feed(request: Request) -> Path | None:
    path = getattr(request.app.state, "live_feed", None)
    return None if path is None else Path(path)


@router.get("")
def live_status(request: Request) -> dict[str, Any]:
    """Whether this server follows a live feed, and whether the flight has started."""
    path = _feed(request)
    return {"feed": None if path is None else path.name,
            "started": bool(path is not None and path.exists())}


def _resume(last: str | None) -> tuple[int | None, int]:
    """(inode, line) from a Last-Event-ID ``INODE:LINE``; (None, 0) when absent or bad."""
    if not last:
        return None, 0
    a, sep, b = last.partition(":")
    if not sep or not a.isdigit() or not b.isdigit():
        return None, 0
    return int(a), int(b)


def _event(ident: str, kind: str, data: str) -> str:
    return f"id: {ident}\nevent: {kind}\ndata: {data}\n\n"


@router.get("/events", response_class=StreamingResponse,
            responses={200: {"content": {"text/event-stream": {}}}})
async def live_events(request: Request,
                      follow: Annotated[bool, Query()] = True,
                      wait: Annotated[float, Query(ge=0, le=60)] = 0.0,
                      last_event_id: Annotated[str | None, Header()] = None) -> StreamingResponse:
    """Server-sent events: the live feed's lines, as they are written."""
    path = _feed(request)
    if path is None:
        raise HTTPException(404, "this server follows no flight: start it with "
                            "sprayplan serve --live OUT/live.jsonl")
    inode, skip = _resume(last_event_id)
    stopping = getattr(request.app.state, "stopping", lambda: False)

    async def stream() -> AsyncIterator[str]:
        nonlocal inode, skip
        yield "retry: 2000\n\n"
        pos, line_no, buf, idle = 0, 0, b"", 0.0
        while True:
            try:
                st = os.stat(path)
            except OSError:
                st = None
            if st is not None:
                if inode is not None and (st.st_ino != inode or st.st_size < pos):
                    if line_no or skip:  # a new flight: start again from its first line
                        yield _event(f"{st.st_ino}:0", "reset", "{}")
                    pos, line_no, buf, skip = 0, 0, b"", 0
                inode = st.st_ino
                if st.st_size > pos:
                    with open(path, "rb") as fh:
                        fh.seek(pos)
                        chunk = fh.read(CHUNK)
                    pos += len(chunk)
                    *lines, buf = (buf + chunk).split(b"\n")
                    ended = False
                    for raw in lines:
                        line_no += 1
                        if line_no <= skip or not raw.strip():
                            continue
                        try:
                            kind = str(json.loads(raw).get("type", "event"))
                        except (ValueError, AttributeError):
                            continue  # not a feed line
                        yield _event(f"{inode}:{line_no}", kind, raw.decode("utf-8", "replace"))
                        idle = 0.0
                        ended = ended or kind == "end"
                    if ended and not follow:
                        return
                    continue
            if not follow and idle >= wait:
                return
            if await request.is_disconnected() or stopping():
                return
            if idle >= KEEPALIVE:
                idle = 0.0
                yield ": keep-alive\n\n"
            await asyncio.sleep(POLL)
            idle += POLL

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})
