"""The web app's history (a mission's plans, what-if re-plans and failed jobs; renaming and
deleting), orthophoto backgrounds, fleet files, offline API docs, export availability and
the API's own words in error messages."""

from __future__ import annotations

import json
import re
import sqlite3
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("fastapi")
pytest.importorskip("rasterio")
from fastapi.testclient import TestClient

from sprayplan import validate
from sprayplan.errors import InputError, Option, mention
from sprayplan.geo import GeoRef
from sprayplan.io import plan_from_dict
from sprayplan.web import create_app
from sprayplan.web.store import Store

from .geo_data import BASE_L93, l93_csv, survey
from .raster_data import COLOURS, CORNER_L93, quadrant_geotiff, read_png

CSV = "id,x,y,z,spray_time\n" + "\n".join(
    f"T{i},{x},{y},2,1" for i, (x, y) in enumerate(
        [(5, 10), (12, 14), (-8, 9), (-15, 20), (2, 25), (20, 5), (-20, 4), (9, 30)])) + "\n"
L93_COLUMNS = "id=tree_no,x=x_l93,y=y_l93,ground_alt=ground_z_m,height=height_m"


def upload(client: TestClient, text: str, name: str = "trees.csv", **form: Any) -> Any:
    return client.post("/api/missions/upload", files={"file": (name, text, "text/csv")},
                       data={k: str(v) for k, v in form.items()})


def wait_job(client: TestClient, job_id: int) -> dict[str, Any]:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        job = client.get(f"/api/jobs/{job_id}").json()
        if job["status"] in ("done", "failed", "cancelled"):
            return job
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish")


def plan(client: TestClient, mission_id: int, **req: Any) -> dict[str, Any]:
    r = client.post("/api/jobs", json={"mission_id": mission_id, "method": "greedy",
                                       "time_limit": 1, **req})
    assert r.status_code == 202, r.text
    return wait_job(client, r.json()["id"])


def fail(client: TestClient, plan_id: int, drone: int, t: float) -> Any:
    return client.post(f"/api/plans/{plan_id}/fail", json={"drone": drone, "time": t, "time_limit": 0.3})


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory):
    app = create_app(tmp_path_factory.mktemp("hist") / "h.db", workers=1)
    with TestClient(app, headers={"X-Sprayplan": "1"}) as c:
        yield c


@pytest.fixture(scope="module")
def geo_mission(client: TestClient) -> dict[str, Any]:
    r = upload(client, l93_csv(survey(12, seed=3)), "trees_l93.csv", drones=2, crs="EPSG:2154",
               base=",".join(str(v) for v in BASE_L93), columns=L93_COLUMNS)
    assert r.status_code == 201, r.text
    return r.json()


def test_history_lists_plans_replans_and_failed_jobs(client: TestClient) -> None:
    mid = upload(client, CSV, base="0,0,0", drones=2, speed=2).json()["id"]
    first = plan(client, mid)
    assert first["status"] == "done", first
    pid = first["plan_id"]
    end = client.get(f"/api/plans/{pid}").json()["makespan"]
    # a what-if re-plan: drone 1 fails half-way
    r = fail(client, pid, 1, end / 2)
    assert r.status_code == 202, r.text
    what_if = wait_job(client, r.json()["id"])
    assert what_if["status"] == "done", what_if["error"]
    # a t beyond the plan's end is refused, naming the field
    r = fail(client, pid, 0, end + 1)
    assert r.status_code == 422 and r.json()["field"] == "time"
    assert f"{end:.1f} s" in r.json()["detail"]
    # a one-drone mission whose drone fails: nobody is left, the job fails with the reason
    solo = upload(client, CSV, base="0,0,0", drones=1, speed=2).json()["id"]
    solo_plan = plan(client, solo)["plan_id"]
    bad = wait_job(client, fail(client, solo_plan, 0, 1.0).json()["id"])
    assert bad["status"] == "failed" and "only drone" in bad["error"]

    h = client.get(f"/api/missions/{mid}/history").json()
    assert [p["id"] for p in h["plans"]] == [pid, what_if["plan_id"]]
    orig, replan = h["plans"]
    assert orig["parent_plan_id"] is None and orig["replan"] is None
    assert replan["parent_plan_id"] == pid
    assert replan["replan"] == {"failed_drone": 1, "at": pytest.approx(end / 2)}
    assert h["jobs"] == [] and h["background"] is None
    hs = client.get(f"/api/missions/{solo}/history").json()
    assert [j["id"] for j in hs["jobs"]] == [bad["id"]]
    assert hs["jobs"][0]["status"] == "failed" and hs["jobs"][0]["parent_plan_id"] == solo_plan

    # where the failed drone stopped: the end of its last flown segment, in the air
    info = client.get(f"/api/plans/{what_if['plan_id']}").json()["replan"]
    assert info["airborne"] in (True, False) and len(info["stopped_at"]) == 3
    assert info["elapsed"] >= info["latency"] >= 0

    # rename both, then delete the original: the re-plan stays, the job loses its plan
    r = client.patch(f"/api/missions/{mid}", json={"name": "  north block  "})
    assert r.status_code == 200 and r.json()["name"] == "north block"
    assert client.get(f"/api/missions/{mid}").json()["mission"]["name"] == "north block"
    r = client.patch(f"/api/plans/{pid}", json={"name": "first try"})
    assert r.status_code == 200 and r.json()["name"] == "first try"
    assert client.get(f"/api/plans/{pid}").json()["name"] == "first try"
    assert client.delete(f"/api/plans/{pid}").status_code == 204
    assert client.get(f"/api/plans/{pid}").status_code == 404
    assert client.delete(f"/api/plans/{pid}").status_code == 404
    h = client.get(f"/api/missions/{mid}/history").json()
    assert [p["id"] for p in h["plans"]] == [what_if["plan_id"]]
    assert [j["id"] for j in h["jobs"]] == [first["id"]]
    assert client.get(f"/api/jobs/{first['id']}").json()["plan_id"] is None
    rec = client.get(f"/api/plans/{what_if['plan_id']}").json()
    validate(*plan_from_dict(rec["plan"]))
    assert client.patch("/api/missions/99999", json={"name": "x"}).status_code == 404
    assert client.get("/api/missions/99999/history").status_code == 404


def test_old_database_gains_the_new_columns(tmp_path: Path) -> None:
    """A database made before plans had names opens, keeps its rows and takes names."""
    db = tmp_path / "old.db"
    con = sqlite3.connect(db)
    con.executescript("""
        CREATE TABLE missions (id INTEGER PRIMARY KEY AUTOINCREMENT, created REAL NOT NULL,
            name TEXT NOT NULL, source TEXT NOT NULL, n INTEGER NOT NULL, drones INTEGER NOT NULL,
            body TEXT NOT NULL);
        CREATE TABLE plans (id INTEGER PRIMARY KEY AUTOINCREMENT, created REAL NOT NULL,
            mission_id INTEGER NOT NULL REFERENCES missions(id) ON DELETE CASCADE, job_id INTEGER,
            method TEXT NOT NULL, makespan REAL NOT NULL, body TEXT NOT NULL, solver TEXT NOT NULL);
        INSERT INTO missions VALUES (1, 0, 'old', 'json', 1, 1, '{"name": "old", "targets": [[1, 2, 3]], "drones": 1}');
        INSERT INTO plans VALUES (1, 0, 1, NULL, 'greedy', 4.5, '{"metrics": {"makespan": 4.5}}', '{}');
        PRAGMA user_version = 1;
    """)
    con.close()
    for _ in range(2):  # and opening it again changes nothing
        store = Store(db)
        row = store.plan(1)
        assert row is not None and row.name is None and row.makespan == 4.5
        store.close()
    store = Store(db)
    assert store.rename_plan(1, "kept") and store.plan(1).name == "kept"
    assert store.rename_mission(1, "renamed") and store.mission(1).body["name"] == "renamed"
    store.close()


def test_background_geotiff_lands_in_the_mission_frame(client: TestClient,
                                                       geo_mission: dict[str, Any]) -> None:
    mid = geo_mission["id"]
    r = client.post(f"/api/missions/{mid}/background",
                    files={"file": ("ortho.tif", quadrant_geotiff(), "image/tiff")})
    assert r.status_code == 201, r.text
    meta = r.json()
    x0, y0, x1, y1 = meta["bounds"]
    png = client.get(meta["url"])
    assert png.status_code == 200 and png.headers["content-type"] == "image/png"
    img = read_png(png.content)
    bands, rows, cols = img.shape
    assert bands == 4
    # pixel size from the bounds; the corner of the quadrants, in the mission frame
    geo = GeoRef(**{k: v for k, v in geo_mission["mission"]["geo"].items() if k != "crs"})
    from pyproj import Transformer

    lon, lat = Transformer.from_crs("EPSG:2154", "EPSG:4326", always_xy=True).transform(*CORNER_L93)
    cx, cy = geo.to_enu(lat, lon, geo.alt)[:2]

    def pixel(x: float, y: float) -> tuple[int, ...]:
        c = int((x - x0) / (x1 - x0) * cols)
        r_ = int((y1 - y) / (y1 - y0) * rows)
        return tuple(int(v) for v in img[:, r_, c])

    d = 3.0  # metres from the corner: well inside each quadrant, beyond any resampling blur
    assert pixel(cx - d, cy + d) == (*COLOURS["nw"], 255)
    assert pixel(cx + d, cy + d) == (*COLOURS["ne"], 255)
    assert pixel(cx - d, cy - d) == (*COLOURS["sw"], 255)
    assert pixel(cx + d, cy - d) == (*COLOURS["se"], 255)
    assert client.get(f"/api/missions/{mid}/history").json()["background"]["bounds"] == meta["bounds"]
    # a new upload replaces it; delete removes it
    assert client.delete(f"/api/missions/{mid}/background").status_code == 204
    assert client.get(f"/api/missions/{mid}/background.png").status_code == 404


def test_background_refusals_name_the_file(client: TestClient, geo_mission: dict[str, Any]) -> None:
    mid = geo_mission["id"]
    r = client.post(f"/api/missions/{mid}/background", files={"file": ("x.tif", b"not an image")})
    assert r.status_code == 422 and r.json()["field"] == "file" and "x.tif" in r.json()["detail"]
    # a GeoTIFF of somewhere else
    from rasterio.io import MemoryFile
    from rasterio.transform import from_origin

    with MemoryFile() as mem:
        with mem.open(driver="GTiff", width=4, height=4, count=1, dtype="uint8", crs="EPSG:2154",
                      transform=from_origin(700_000, 6_600_000, 1, 1)) as dst:
            dst.write(np.full((1, 4, 4), 9, dtype=np.uint8))
        far = bytes(mem.read())
    r = client.post(f"/api/missions/{mid}/background", files={"file": ("far.tif", far)})
    assert r.status_code == 422 and "does not cover" in r.json()["detail"]
    # a decompression bomb: 900 million pixels in a few MB; refused before it is read
    with MemoryFile() as mem:
        with mem.open(driver="GTiff", width=30_000, height=30_000, count=3, dtype="uint8",
                      crs="EPSG:2154", compress="deflate", tiled=True,
                      transform=from_origin(974_000, 6_582_000, 0.02, 0.02)):
            pass
        bomb = bytes(mem.read())
    r = client.post(f"/api/missions/{mid}/background", files={"file": ("bomb.tif", bomb)})
    assert r.status_code == 422 and "downsample" in r.json()["detail"]
    r = client.post(f"/api/missions/{mid}/background", files={"file": ("empty.tif", b"")})
    assert r.status_code == 422 and "empty" in r.json()["detail"]
    local = upload(client, CSV, base="0,0,0").json()["id"]
    r = client.post(f"/api/missions/{local}/background",
                    files={"file": ("ortho.tif", quadrant_geotiff(half=10))})
    assert r.status_code == 422 and "local metres" in r.json()["detail"]


def test_exports_say_which_formats_a_plan_can_produce(client: TestClient,
                                                      geo_mission: dict[str, Any]) -> None:
    local = upload(client, CSV, base="0,0,0", drones=2).json()["id"]
    rec = client.get(f"/api/plans/{plan(client, local)['plan_id']}").json()
    status = {x["key"]: x for x in rec["exports"]}
    for key in ("qgc", "wpl", "geojson", "kml"):
        assert status[key]["available"] is False and "local metres" in status[key]["reason"]
        # and the server agrees: the download is refused with a reason
        r = client.get(status[key]["url"])
        assert r.status_code == 422 and r.json()["detail"]
    for key in ("json", "csv", "png", "zip"):
        assert status[key].get("available", True) is True
        assert client.get(status[key]["url"]).status_code == 200
    geo = client.get(f"/api/plans/{plan(client, geo_mission['id'])['plan_id']}").json()
    assert all(x.get("available", True) for x in geo["exports"])


def test_fleet_file_upload_makes_a_mission_with_those_drones(client: TestClient) -> None:
    mid = upload(client, CSV, base="0,0,0", drones=3).json()["id"]
    fleet = {"defaults": {"swap_time": 30}, "drones": [
        {"name": "sprayer", "speed": 5, "endurance": 600, "tank": 20},
        {"name": "scout", "speed": 9, "endurance": 900, "tank": 10}]}
    r = client.post(f"/api/missions/{mid}/fleet",
                    files={"file": ("fleet.json", json.dumps(fleet), "application/json")})
    assert r.status_code == 201, r.text
    new = r.json()
    assert new["id"] != mid and new["drones"] == 2 and new["source"] == "fleet:fleet.json"
    drones = new["mission"]["fleet"]
    assert drones[1]["name"] == "scout" and drones[1]["speed"] == 9
    assert all(d["swap_time"] == 30 for d in drones)
    assert new["mission"]["targets"] == client.get(f"/api/missions/{mid}").json()["mission"]["targets"]
    r = client.post(f"/api/missions/{mid}/fleet", files={"file": ("fleet.json", "{not json")})
    assert r.status_code == 422 and "fleet.json" in r.json()["detail"]
    yaml_text = "drones:\n  - {preset: t20p, count: 2}\n"
    r = client.post(f"/api/missions/{mid}/fleet", files={"file": ("f.yaml", yaml_text)})
    assert r.status_code == 201 and r.json()["drones"] == 2


def test_errors_use_api_field_names_and_plain_numbers(client: TestClient) -> None:
    r = upload(client, CSV)  # no base
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert "base" in detail and "--" not in detail
    # a geo survey's missing base: the library names the option, each adapter renders it
    e = InputError(f"a geo survey needs the base position ({mention('base')} LAT,LON[,ALT])",
                   file="t.csv", field=Option("base"))
    assert str(e) == "t.csv, field 'base': a geo survey needs the base position ('base' LAT,LON[,ALT])"
    assert e.describe(lambda n: "--" + n) == \
        "t.csv, field '--base': a geo survey needs the base position (--base LAT,LON[,ALT])"
    r = upload(client, l93_csv(survey()), crs="EPSG:2154", columns=L93_COLUMNS)
    assert r.status_code == 422 and r.json()["field"] == "base", r.text
    assert "('base' LAT,LON[,ALT])" in r.json()["detail"] and "--" not in r.json()["detail"]


def test_docs_need_no_network(client: TestClient) -> None:
    for page in ("/docs", "/redoc"):
        html = client.get(page).text
        assert not re.findall(r"https?://", html), f"{page} loads from outside: {html}"
        assets = re.findall(r'(?:src|href)="(/[^"]+)"', html)
        assert any(a.endswith(".js") for a in assets)
        for a in assets:
            assert client.get(a).status_code == 200, a
    assert "swagger-ui.css" in client.get("/docs").text
    assert client.get("/openapi.json").json()["info"]["title"] == "sprayplan"
