"""The map page in a real browser: Debian's chromium driven by Playwright, against
``sprayplan serve`` started as a subprocess on a free loopback port.

From a CSV upload to a plan drawn in SVG (one path per sortie, tagged with its drone), a
downloaded export, a simulated drone failure, a preset fleet whose plan needs several
sorties per drone, and screenshots in test-artifacts/.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

CHROMIUM = "/usr/bin/chromium"
ARTIFACTS = Path(__file__).resolve().parents[1] / "test-artifacts"


def _missing(what: str) -> None:
    """Skip the browser tests, except on CI (``CI`` set), where they must run: fail."""
    if os.environ.get("CI", "").lower() not in ("", "0", "false", "no"):
        pytest.fail(f"{what}, and CI is set: the browser tests must run on CI", pytrace=False)
    pytest.skip(what, allow_module_level=True)


if not Path(CHROMIUM).exists():
    _missing(f"{CHROMIUM} is absent (apt-get install chromium; .ci/run installs it)")
try:
    import httpx
    import playwright.sync_api as playwright_api
except ImportError as e:
    _missing(f"{e.name} is not installed (pip install -e '.[dev]')")
expect = playwright_api.expect

from sprayplan import validate  # noqa: E402
from sprayplan.io import plan_from_dict  # noqa: E402

from .web_cases import served  # noqa: E402

CSV = "id,x,y,z,spray_time\n" + "\n".join(
    f"T{i},{x},{y},{z},{s}" for i, (x, y, z, s) in enumerate([
        (5, 10, 2, 1), (12, 14, 3, 2), (-8, 9, 2.5, 1), (-15, 20, 2, 1.5), (2, 25, 3, 1),
        (20, 5, 2, 2), (-20, 4, 2, 1), (9, 30, 3.5, 1), (-3, 16, 2, 1), (16, 22, 2, 1),
        (-11, 28, 2.2, 1), (24, 15, 3, 1.2),
    ])) + "\n"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with served(tmp_path_factory.mktemp("browser")) as url:
        yield url


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    with playwright_api.sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=CHROMIUM, headless=True,
            args=["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--no-first-run", "--disable-sync"],
        )
        yield b
        b.close()


def used_drones(url: str, plan_id: int) -> list[int]:
    rec = httpx.get(f"{url}/api/plans/{plan_id}").json()
    return [d["drone"] for d in rec["drones"] if d["targets"] > 0]


def plan_sorties(url: str, plan_id: int) -> int:
    rec = httpx.get(f"{url}/api/plans/{plan_id}").json()
    return sum(d["sorties"] for d in rec["drones"])


def drawn_drones(page) -> list[int]:
    """The distinct drones the map draws (each sortie is its own path)."""
    routes = page.locator("#map path.route")
    return sorted({int(routes.nth(i).get_attribute("data-drone")) for i in range(routes.count())})


def test_upload_plan_draw_download_fail(server: str, browser, tmp_path: Path) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    context, page, outside, errors = local_page(browser, server, allow=(), accept_downloads=True,
                                                viewport={"width": 1400, "height": 1000})
    requested: list[str] = []
    page.on("request", lambda r: requested.append(r.url))
    page.goto(server + "/")
    page.wait_for_selector("body[data-ready='1']")

    # a bad file first: the error names the row and the field
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,z\n1,2,3\n4,oops,6\n")
    page.set_input_files("#file", str(bad))
    page.click("#upload")
    page.wait_for_selector("#upload-error:not([hidden])")
    assert "row 3" in page.inner_text("#upload-error") and "'y'" in page.inner_text("#upload-error")

    upload_form(page, tmp_path / "trees.csv", CSV, base="0,0,0", drones="3", speed="2")
    expect(page.locator("#mission-info")).to_contain_text("12 trees")
    assert page.locator("#map circle.target").count() == 12
    assert page.locator("#map rect.base").count() == 1

    page.select_option("#method", "greedy")
    page.fill("#time-limit", "2")
    page.click("#plan")
    page.wait_for_selector("#downloads a[data-format='json']", timeout=90_000)
    plan_id = int(page.get_attribute("#plan-title", "data-plan"))
    used = used_drones(server, plan_id)
    routes = page.locator("#map path.route")
    assert drawn_drones(page) == used and len(used) >= 2
    assert routes.count() == plan_sorties(server, plan_id)
    assert len({routes.nth(i).get_attribute("stroke") for i in range(routes.count())}) == len(used)
    assert page.locator("#drone-table tbody tr").count() == 3
    assert "done, best makespan" in page.inner_text("#progress-text")
    assert any(u.endswith("/events") for u in requested)  # progress came by server-sent events
    page.screenshot(path=str(ARTIFACTS / "web-plan.png"), full_page=True)

    with page.expect_download() as dl:
        page.click("#downloads a[data-format='json']")
    path = tmp_path / dl.value.suggested_filename
    dl.value.save_as(path)
    assert path.suffix == ".json"
    plan, reported = plan_from_dict(json.loads(path.read_text()))
    validate(plan, reported)
    assert plan.mission.n == 12 and plan.mission.m == 3
    assert [i for i, t in enumerate(plan.tours) if t] == used

    with page.expect_download() as dl:
        page.click("#downloads a[data-format='zip']")
    assert dl.value.suggested_filename.endswith(".zip")

    # drone 0 fails at t = 0: it keeps nothing, the others take over its targets
    page.select_option("#fail-drone", "0")
    page.fill("#fail-time", "0")
    page.click("#fail")
    page.wait_for_selector("#replan-note:not([hidden])", timeout=90_000)
    note = page.inner_text("#replan-note")
    assert "What if Drone 1 fails" in note and "(measured)" in note
    assert page.locator("#map #fail-mark").count() == 1
    new_id = int(page.get_attribute("#plan-title", "data-plan"))
    assert new_id != plan_id
    now_used = used_drones(server, new_id)
    assert 0 not in now_used
    assert drawn_drones(page) == now_used
    assert page.locator("#map path.route").count() == plan_sorties(server, new_id)
    page.screenshot(path=str(ARTIFACTS / "web-replan.png"), full_page=True)

    # a t beyond the plan's end is refused next to the button
    page.fill("#fail-time", "99999")
    page.click("#fail")
    expect(page.locator("#fail-error")).to_contain_text("after the plan's end")

    # it persists: a fresh page lists the mission and draws its plan (not the what-if);
    # the history lists both, the re-plan under its plan, and opens either
    page.reload()
    page.wait_for_selector("body[data-ready='1']")
    value = page.locator("#mission-select option").nth(1).get_attribute("value")
    page.select_option("#mission-select", value)
    expect(page.locator("#plan-title")).to_have_attribute("data-plan", str(plan_id))
    assert drawn_drones(page) == used
    assert page.locator(f"#history li[data-plan='{plan_id}']").count() == 1
    assert page.locator(f"#history li.sub[data-plan='{new_id}']").count() == 1
    page.click(f"#history li[data-plan='{new_id}'] button.open")
    expect(page.locator("#plan-title")).to_have_attribute("data-plan", str(new_id))
    assert drawn_drones(page) == now_used
    # local metres: the flight-software formats are not offered, and the page says why
    assert page.locator("#downloads a[data-format='qgc']").count() == 0
    assert "local metres" in page.inner_text("#downloads .unavailable")

    assert outside == [], f"the page tried to reach outside the server: {outside}"
    assert errors == [], errors
    context.close()


def test_preset_fleet_draws_each_sortie(server: str, browser, tmp_path: Path) -> None:
    """A DJI T40 fleet with 12 L per tree: 40 L tanks, so each drone flies several sorties;
    the map draws each with its own dash pattern and the sortie table lists them."""
    context, page, _outside, errors = local_page(browser, server, allow=(),
                                                 viewport={"width": 1400, "height": 1100})
    page.goto(server + "/")
    page.wait_for_selector("body[data-ready='1']")
    keys = [page.locator("#preset option").nth(i).get_attribute("value")
            for i in range(page.locator("#preset option").count())]
    assert keys == ["", *sorted(httpx.get(server + "/api/presets").json()["presets"][i]["key"]
                                for i in range(len(keys) - 1))]
    page.select_option("#preset", "t40")
    assert page.input_value("#tank") == "40" and page.input_value("#speed") == "7"
    assert "T40" in page.inner_text("#preset-info")
    upload_form(page, tmp_path / "trees.csv", CSV, base="0,0,0", drones="2", dose="12",
                swap_time="75")
    expect(page.locator("#mission-info")).to_contain_text("2 × DJI Agras T40")
    assert page.input_value("#preset") == "t40" and page.input_value("#dose") == "12"
    page.select_option("#method", "greedy")
    page.fill("#time-limit", "2")
    page.click("#plan")
    page.wait_for_selector("#downloads a[data-format='json']", timeout=90_000)
    plan_id = int(page.get_attribute("#plan-title", "data-plan"))
    rec = httpx.get(f"{server}/api/plans/{plan_id}").json()
    plan, reported = plan_from_dict(rec["plan"])
    validate(plan, reported)
    assert all(d.swap_time == 75.0 and d.tank == 40.0 for d in plan.mission.drones)
    n_sorties = sum(len(r.sorties) for r in plan.routes)
    assert n_sorties >= 4  # 144 L in 40 L tanks
    routes = page.locator("#map path.route")
    assert routes.count() == n_sorties
    assert drawn_drones(page) == [k for k, r in enumerate(plan.routes) if r.sorties]
    drawn = {(int(routes.nth(i).get_attribute("data-drone")), int(routes.nth(i).get_attribute("data-sortie")))
             for i in range(routes.count())}
    assert drawn == {(k, i) for k, r in enumerate(plan.routes) for i in range(len(r.sorties))}
    # within a drone, sorties differ by dash pattern
    for k, r in enumerate(plan.routes):
        dashes = {page.locator(f"#map path.route[data-drone='{k}'][data-sortie='{i}']")
                  .get_attribute("stroke-dasharray") for i in range(len(r.sorties))}
        assert len(dashes) == len(r.sorties)
    # litres per drone in the drone table, one row per sortie in the (open) sortie table
    cells = page.locator("#drone-table tbody tr")
    for k in range(plan.mission.m):
        row = cells.nth(k).locator("td")
        assert row.nth(3).inner_text() == str(len(plan.routes[k].sorties))
        assert float(row.nth(8).inner_text()) == pytest.approx(sum(plan.metrics.sortie_litres[k]), abs=0.05)
    assert page.locator("#sorties-box").get_attribute("open") is not None
    srows = page.locator("#sortie-table tbody tr")
    assert srows.count() == n_sorties
    first = srows.nth(0).locator("td")
    assert float(first.nth(4).inner_text()) == pytest.approx(plan.metrics.sortie_litres[0][0], abs=0.05)
    assert first.nth(6).inner_text().endswith("%")
    assert "144.0 L" in page.inner_text("#sorties-summary")
    assert f"{n_sorties} charged batteries needed" in page.inner_text("#sorties-summary")
    # a sortie that lands with less than 10 % of the battery (no reserve is set) is flagged
    low = [(s["drone"], s["sortie"]) for s in rec["sorties"]
           if plan.mission.drones[s["drone"]].endurance - s["time"]
           < 0.1 * plan.mission.drones[s["drone"]].endurance]
    flagged = page.locator("#sortie-table tr.low-reserve")
    assert sorted((int(flagged.nth(i).get_attribute("data-drone")), int(flagged.nth(i).get_attribute("data-sortie")))
                  for i in range(flagged.count())) == sorted(low)
    assert page.locator("#warnings li").count() == len(low)
    assert page.locator("#warnings").is_visible() == bool(low)
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "web-sorties.png"), full_page=True)
    assert errors == [], errors
    context.close()


def test_geo_csv_to_downloaded_qgc_plan(server: str, browser, tmp_path: Path) -> None:
    """A grower's lat/lon survey: upload, plan, download the QGroundControl missions."""
    import zipfile
    from importlib import resources

    import jsonschema

    from .geo_data import base_latlon, latlon_csv, survey

    context, page, _outside, _errors = local_page(browser, server, allow=(), accept_downloads=True)
    page.goto(server + "/")
    page.wait_for_selector("body[data-ready='1']")
    upload_form(page, tmp_path / "orchard.csv", latlon_csv(survey(15, seed=5)),
                base=",".join(f"{v:.9f}" for v in base_latlon()), drones="2", speed="3")
    expect(page.locator("#mission-info")).to_contain_text("15 trees")
    page.select_option("#method", "greedy")
    page.click("#plan")
    page.wait_for_selector("#downloads a[data-format='qgc']", timeout=90_000)
    with page.expect_download() as dl:
        page.click("#downloads a[data-format='qgc']")
    path = tmp_path / dl.value.suggested_filename
    dl.value.save_as(path)
    schema = json.loads(resources.files("sprayplan.export.schemas")
                        .joinpath("qgc_plan.schema.json").read_text())
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        assert names and all(n.endswith(".plan") for n in names)
        for n in names:
            doc = json.loads(z.read(n))
            jsonschema.validate(doc, schema)
            assert doc["fileType"] == "Plan"
    context.close()


def upload_form(page, path: Path, text: str, **fields: str) -> None:
    """Upload ``text`` as the file ``path`` through the page's form, after filling each of
    ``fields`` (the input's id, ``_`` for ``-``) with its value."""
    path.write_text(text)
    page.set_input_files("#file", str(path))
    for key, value in fields.items():
        page.fill(f"#{key.replace('_', '-')}", value)
    page.click("#upload")


def local_page(browser, server: str, allow: tuple[str, ...] = ("blob:", "data:"), **context_args):
    """A page that may reach only the server (and URLs starting with one of ``allow``): every
    other request is recorded and refused. Returns (context, page, refused URLs, page errors)."""
    context = browser.new_context(**context_args)
    outside: list[str] = []

    def only_local(route) -> None:
        if route.request.url.startswith((server, *allow)):
            route.continue_()
        else:
            outside.append(route.request.url)
            route.abort()

    context.route("**/*", only_local)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    return context, page, outside, errors


def planned_demo(server: str) -> tuple[int, int]:
    """A demo mission with a plan, made through the API: (mission id, plan id)."""
    headers = {"X-Sprayplan": "1"}
    mid = httpx.post(server + "/api/missions/demo", json={"n": 40, "drones": 3, "speed": 2},
                     headers=headers).json()["id"]
    job = httpx.post(server + "/api/jobs", json={"mission_id": mid, "method": "greedy",
                                                 "time_limit": 1}, headers=headers).json()
    deadline = time.monotonic() + 90
    while job["status"] not in ("done", "failed", "cancelled") and time.monotonic() < deadline:
        time.sleep(0.1)
        job = httpx.get(f"{server}/api/jobs/{job['id']}").json()
    assert job["status"] == "done", job
    return mid, job["plan_id"]


@pytest.mark.parametrize("width,height", [(390, 844), (820, 1180)])
def test_phone_and_tablet_layout(server: str, browser, width: int, height: int) -> None:
    """At phone and tablet widths the map comes first, is about as wide as the screen and
    tall enough to read; the forms below it are folded; tree ids show on tap."""
    mid, pid = planned_demo(server)
    context, page, outside, errors = local_page(browser, server, viewport={"width": width, "height": height},
                                                has_touch=True)
    page.goto(server + "/")
    page.wait_for_selector("body[data-ready='1']")
    panels = page.locator("#controls details.panel")
    open_panels = [panels.nth(i).get_attribute("id") for i in range(panels.count())
                   if panels.nth(i).get_attribute("open") is not None]
    assert open_panels == ["panel-mission"]  # the forms are folded
    page.click("#panel-history summary")
    page.select_option("#mission-select", str(mid))
    expect(page.locator("#plan-title")).to_have_attribute("data-plan", str(pid))
    page.evaluate("window.scrollTo(0, 0)")
    box = page.locator("#map").bounding_box()
    assert box["width"] >= 0.9 * width
    assert box["height"] >= 250 and box["height"] <= height
    controls = page.locator("#controls").bounding_box()
    assert controls["y"] >= box["y"] + box["height"]  # map first
    assert box["y"] < height / 3
    # the plan title does not wrap one word a line
    title = page.locator("#plan-title").bounding_box()
    assert title["width"] >= 0.8 * width and title["height"] < 5 * 24
    # no sideways scrolling of the page itself
    assert page.evaluate("document.documentElement.scrollWidth") <= width
    # the legend names the drones that fly; a tap on a tree shows its id
    rec = httpx.get(f"{server}/api/plans/{pid}").json()
    assert page.locator("#legend .item[data-drone]").count() == sum(1 for d in rec["drones"] if d["sorties"])
    tree = page.locator("#map circle.target").nth(3)
    tree.click()
    tip = page.locator("#tooltip")
    expect(tip).to_be_visible()
    ident = rec["plan"]["mission"]["ids"][3]
    assert f"tree {ident}:" in tip.inner_text()
    # the scale bar and the north arrow are drawn inside the map
    expect(page.locator("#north")).to_be_visible()
    expect(page.locator("#scale-text")).to_be_visible()  # (a level line has no height)
    north = page.locator("#north").bounding_box()
    assert box["x"] + box["width"] / 2 < north["x"] < box["x"] + box["width"]
    assert box["y"] <= north["y"] < box["y"] + box["height"] / 3
    line = page.locator("#scale-line").bounding_box()
    assert line["width"] > 20 and box["y"] <= line["y"] <= box["y"] + box["height"]
    assert page.locator("#scale-text").text_content().endswith(" m")
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"web-{width}px.png"), full_page=True)
    assert outside == [] and errors == [], (outside, errors)
    context.close()


def test_geo_survey_mapping_and_geotiff_background(server: str, browser, tmp_path: Path) -> None:
    """A Lambert-93 survey whose columns are not named x/y: the page reads the header and
    offers the mapping; then an orthophoto GeoTIFF is drawn under the routes."""
    pytest.importorskip("rasterio")
    from .geo_data import BASE_L93, l93_csv, survey
    from .raster_data import quadrant_geotiff

    context, page, outside, errors = local_page(browser, server, viewport={"width": 1280, "height": 900})
    page.goto(server + "/")
    page.wait_for_selector("body[data-ready='1']")
    trees = tmp_path / "trees_l93.csv"
    trees.write_text(l93_csv(survey(12, seed=3)))
    page.set_input_files("#file", str(trees))
    expect(page.locator("#mapping")).to_be_visible()
    assert "x_l93" in page.inner_text("#mapping-head")
    assert "x=x_l93,y=y_l93,ground_alt=ground_z_m,height=height_m" in page.inner_text("#mapping")
    # the guesses from the header names fill the mapping
    assert page.input_value("#mapping select[data-role='x']") == "x_l93"
    assert page.input_value("#mapping select[data-role='height']") == "height_m"
    page.select_option("#mapping select[data-role='ground_alt']", "ground_z_m")
    page.select_option("#mapping select[data-role='id']", "tree_no")
    assert "ground_alt=ground_z_m" in page.input_value("#columns")
    page.fill("#crs", "EPSG:2154")
    page.fill("#base", ",".join(str(v) for v in BASE_L93))
    page.fill("#drones", "2")
    page.click("#upload")
    expect(page.locator("#mission-info")).to_contain_text("geo-referenced")
    assert page.locator("#upload-error").is_hidden()
    tif = tmp_path / "ortho.tif"
    tif.write_bytes(quadrant_geotiff())
    page.set_input_files("#bg-file", str(tif))
    page.click("#bg-upload")
    page.wait_for_selector("#map #background image")
    href = page.get_attribute("#map #background image", "href")
    assert httpx.get(server + href).headers["content-type"] == "image/png"
    # the image sits under the trees: its box contains every tree
    img = page.locator("#map #background image").bounding_box()
    for i in range(page.locator("#map circle.target").count()):
        c = page.locator("#map circle.target").nth(i).bounding_box()
        assert img["x"] <= c["x"] and c["x"] + c["width"] <= img["x"] + img["width"]
        assert img["y"] <= c["y"] and c["y"] + c["height"] <= img["y"] + img["height"]
    ARTIFACTS.mkdir(exist_ok=True)
    page.evaluate("window.scrollTo(0, 0)")
    page.screenshot(path=str(ARTIFACTS / "web-background.png"))
    assert outside == [] and errors == [], (outside, errors)
    context.close()


def test_api_docs_load_with_no_network(server: str, browser) -> None:
    context, page, outside, _errors = local_page(browser, server)
    page.goto(server + "/docs")
    expect(page.locator(".swagger-ui .info .title")).to_contain_text("sprayplan", timeout=30_000)
    assert page.locator(".swagger-ui .opblock").count() > 10
    assert outside == [], outside
    context.close()


def test_fleet_file_from_the_page(server: str, browser, tmp_path: Path) -> None:
    mid, _ = planned_demo(server)
    context, page, outside, errors = local_page(browser, server, viewport={"width": 1280, "height": 900})
    page.goto(server + "/")
    page.wait_for_selector("body[data-ready='1']")
    page.select_option("#mission-select", str(mid))
    expect(page.locator("#mission-info")).to_contain_text(f"Mission #{mid}:")
    bad = tmp_path / "fleet.json"
    bad.write_text('{"drones": []}')
    page.set_input_files("#fleet-file", str(bad))
    page.click("#fleet-upload")
    expect(page.locator("#fleet-error")).to_contain_text("no drones")
    good = tmp_path / "mixed.json"
    good.write_text(json.dumps({"drones": [{"name": "sprayer", "speed": 5, "endurance": 600},
                                             {"name": "scout", "speed": 9, "endurance": 900}]}))
    page.set_input_files("#fleet-file", str(good))
    page.click("#fleet-upload")
    expect(page.locator("#mission-info")).to_contain_text("2 drones (mixed fleet)")
    assert page.locator("#fleet-error").is_hidden()
    assert page.input_value("#speed") == "" and page.get_attribute("#speed", "placeholder") == "per drone"
    assert outside == [] and errors == [], (outside, errors)
    context.close()


def test_server_unreachable_is_said_in_plain_words(server: str, browser) -> None:
    context, page, _outside, errors = local_page(browser, server, viewport={"width": 1280, "height": 900})
    page.goto(server + "/")
    page.wait_for_selector("body[data-ready='1']")
    page.route("**/api/**", lambda route: route.abort())  # as if the server went away
    page.click("#demo")
    expect(page.locator("#upload-error")).to_contain_text("server unreachable, retrying")
    assert "Failed to fetch" not in page.inner_text("#upload-error")
    expect(page.locator("#server-status")).to_contain_text("server unreachable, retrying")
    page.unroute("**/api/**")
    expect(page.locator("#server-status")).not_to_contain_text("unreachable", timeout=10_000)
    assert errors == [], errors
    context.close()


def test_reopening_a_mission_follows_its_running_job(server: str, browser) -> None:
    """A job started elsewhere (another tab, the API) is followed when its mission is
    opened, and its plan is drawn when it ends; another mission shows no stale status."""
    mid, first = planned_demo(server)
    other, _ = planned_demo(server)
    job = httpx.post(server + "/api/jobs", json={"mission_id": mid, "method": "memetic", "time_limit": 8},
                     headers={"X-Sprayplan": "1"}).json()
    context, page, outside, errors = local_page(browser, server, viewport={"width": 1280, "height": 900})
    page.goto(server + "/")
    page.wait_for_selector("body[data-ready='1']")
    page.select_option("#mission-select", str(mid))
    expect(page.locator("#progress-text")).to_contain_text(f"Job #{job['id']}")
    assert page.locator("#plan").is_disabled()
    page.select_option("#mission-select", str(other))
    expect(page.locator("#progress-text")).to_have_text("")
    assert page.locator("#plan").is_enabled()
    page.select_option("#mission-select", str(mid))
    deadline = time.monotonic() + 90
    while (done := httpx.get(f"{server}/api/jobs/{job['id']}").json())["status"] != "done":
        assert time.monotonic() < deadline and done["status"] in ("queued", "running"), done
        time.sleep(0.2)
    # followed to its end (or, had it ended before, drawn as the newest plan)
    expect(page.locator("#plan-title")).to_have_attribute("data-plan", str(done["plan_id"]))
    assert done["plan_id"] != first
    assert outside == [] and errors == [], (outside, errors)
    context.close()
