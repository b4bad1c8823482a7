"""The live view in a real browser: Debian's chromium driven by Playwright against
``sprayplan serve --live FEED`` on a free loopback port, while the test writes the feed as
``sprayplan fly`` does: the drone marker follows each position, sprayed trees turn green,
a re-plan draws the drone's new trees, the end shows the verdict."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = "/usr/bin/chromium"
if not Path(CHROMIUM).exists():
    if os.environ.get("CI", "").lower() not in ("", "0", "false", "no"):
        pytest.fail(f"{CHROMIUM} is absent, and CI is set: the browser tests must run on CI",
                    pytrace=False)
    pytest.skip(f"{CHROMIUM} is absent", allow_module_level=True)
httpx = pytest.importorskip("httpx")
playwright_api = pytest.importorskip("playwright.sync_api")
expect = playwright_api.expect

from sprayplan.live.feed import LiveFeed  # noqa: E402
from sprayplan.mission import Mission  # noqa: E402

from .web_cases import served as serve  # noqa: E402


@pytest.fixture()
def served(tmp_path: Path) -> Iterator[tuple[str, Path]]:
    feed = tmp_path / "fly" / "live.jsonl"
    with serve(tmp_path, "--live", str(feed)) as url:
        yield url, feed


def test_the_map_follows_a_flight(served: tuple[str, Path]) -> None:
    url, path = served
    mission = Mission.build([0, 0, 0], [[20, 0, 2], [0, 24, 3], [-10, 8, 1]], drones=2,
                            speed=2.0)
    with playwright_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                              args=["--no-sandbox", "--disable-gpu", "--no-first-run"])
        page = b.new_page(viewport={"width": 1200, "height": 900})
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url + "/")
        expect(page.locator("#panel-live")).to_be_visible()
        feed = LiveFeed(path, mission, every=0.0)  # the flight starts after the page opened
        feed.position(1.0, 1, np.array([2.0, 3.0, 5.0]), "air", 99)
        marker = page.locator("#live-layer g.live-drone[data-drone='1'] circle")
        expect(marker).to_have_attribute("cx", "2")
        expect(marker).to_have_attribute("cy", "-3")
        feed.position(2.0, 1, np.array([12.0, 1.5, 5.0]), "air", 98)
        expect(marker).to_have_attribute("cx", "12")
        feed.write({"type": "spray", "t": 6.0, "drone": 1, "target": 0, "start": 4.0, "end": 6.0})
        expect(page.locator("#targets circle[data-target='0']")).to_have_class("target sprayed")
        expect(page.locator("#live-status")).to_contain_text("1/3 trees sprayed")
        feed.write({"type": "replan", "t": 7.0, "unserved": [],
                    "plans": [{"drone": 1, "first": [2], "sorties": [[1]]}]})
        line = page.locator("#live-layer g.live-drone[data-drone='1'] polyline")
        expect(line).to_have_attribute("points", "12,-1.5 -10,-8 0,-24")
        expect(page.locator("#live-log li.replan")).to_contain_text("re-planned over 1 drone")
        feed.write({"type": "event", "kind": "fail", "t": 8.0, "drone": 0,
                    "message": "drone 1 out: crash"})
        expect(page.locator("#live-log li.fail")).to_contain_text("drone 1 out: crash")
        feed.close({"t": 30.0, "ok": True, "summary": "3/3 sprayed, checker ok"})
        expect(page.locator("#live-status")).to_contain_text("checker ok")
        assert errors == []
        b.close()
