"""The HTTP API, through FastAPI's TestClient: missions, background jobs, plans, exports,
errors, limits, persistence across a restart and the cap on solver processes."""

from __future__ import annotations

import csv
import io
import json
import re
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("fastapi")
from fastapi.testclient import TestClient

from sprayplan import Mission, solve, validate
from sprayplan.cli import main as cli_main
from sprayplan.fleet import PRESETS
from sprayplan.io import mission_to_dict, parse_targets_csv, plan_from_dict, read_mission
from sprayplan.options import MissionOptions
from sprayplan.web import Limits, create_app
from sprayplan.web.store import RUNNING, Store

from .web_cases import CSRF, TERMINAL, upload, wait_job


def api_client(app: Any, **kw: Any) -> TestClient:
    """A client that sends what the page sends."""
    return TestClient(app, headers=CSRF, **kw)


def trees_csv(n: int = 12, seed: int = 3, spray: bool = True) -> str:
    rng = np.random.default_rng(seed)
    rows = ["id,x,y,z" + (",spray_time" if spray else "")]
    for i in range(n):
        x, y = rng.uniform(-30, 30, size=2)
        z = rng.uniform(1, 4)
        rows.append(f"T{i},{x:.3f},{y:.3f},{z:.3f}" + (f",{rng.uniform(1, 3):.2f}" if spray else ""))
    return "\n".join(rows) + "\n"


def plan_job(client: TestClient, mission_id: int, **req: Any) -> dict[str, Any]:
    r = client.post("/api/jobs", json={"mission_id": mission_id, "method": "greedy", **req})
    assert r.status_code == 202, r.text
    return wait_job(client, r.json()["id"])


def stored_plan(client: TestClient, plan_id: int):
    rec = client.get(f"/api/plans/{plan_id}").json()
    plan, reported = plan_from_dict(rec["plan"])
    return rec, validate(plan, reported)


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory):
    app = create_app(tmp_path_factory.mktemp("web") / "shared.db", workers=2)
    with api_client(app) as c:
        yield c


@pytest.fixture(scope="module")
def csv_mission(client: TestClient) -> dict[str, Any]:
    r = upload(client, trees_csv(), base="0,-40,0", drones=3, speed=2.5)
    assert r.status_code == 201, r.text
    return r.json()


# missions, plans, exports ----------------------------------------------------------------
def test_csv_upload_plan_and_exports(client: TestClient, csv_mission: dict[str, Any]) -> None:
    text = trees_csv()
    table = parse_targets_csv(text)
    m = csv_mission["mission"]
    assert csv_mission["n"] == 12 and m["drones"] == 3 and m["speed"] == 2.5
    assert m["ids"] == list(table.ids)
    np.testing.assert_allclose(m["targets"], table.xyz)
    np.testing.assert_allclose(m["spray_time"], table.spray_time)

    job = plan_job(client, csv_mission["id"], seed=4)
    assert job["status"] == "done", job
    assert job["progress"]["best"] > 0 and job["progress"]["gap"] is not None
    rec, plan = stored_plan(client, job["plan_id"])
    # the web layer adds nothing: the same plan as solve() on the same mission
    direct = solve(Mission.build([0, -40, 0], table.xyz, drones=3, speed=2.5,
                                 spray_time=table.spray_time, ids=table.ids), "greedy", seed=4)
    assert plan.tours == direct.plan.tours
    assert rec["makespan"] == pytest.approx(direct.makespan)
    assert [d["targets"] for d in rec["drones"]] == [len(t) for t in direct.plan.tours]
    assert [d["working_time"] for d in rec["drones"]] == pytest.approx(direct.plan.metrics.working_time)
    assert all(d["litres"] is None for d in rec["drones"])  # no doses, no litres
    assert rec["totals"]["sorties"] == len(rec["sorties"]) == sum(len(r.sorties) for r in plan.routes)

    pid = job["plan_id"]
    r = client.get(f"/api/plans/{pid}/exports/json")
    assert r.status_code == 200 and "attachment" in r.headers["content-disposition"]
    again, reported = plan_from_dict(r.json())
    validate(again, reported)
    assert again.tours == plan.tours

    r = client.get(f"/api/plans/{pid}/exports/csv")
    assert r.headers["content-disposition"].endswith('.csv"')
    rows = list(csv.DictReader(io.StringIO(r.text)))
    index = {tid: i for i, tid in enumerate(again.mission.ids)}  # plan.csv names targets by id
    assert sorted(index[row["target"]] for row in rows) == list(range(12))
    for k, tour in enumerate(plan.tours):  # drones counted from 1
        assert [index[row["target"]] for row in rows if int(row["drone"]) == k + 1] == tour

    r = client.get(f"/api/plans/{pid}/exports/zip")
    z = zipfile.ZipFile(io.BytesIO(r.content))
    names = z.namelist()
    listed = client.get("/api/exports").json()["formats"]
    assert {f["key"] for f in listed} >= {"json", "csv", "png", "qgc", "wpl", "geojson", "kml"}
    # a local-metres plan has no flight-software exports: the zip says why it skipped them
    assert len(names) == 3 + 1 and "SKIPPED.txt" in names
    assert z.read("SKIPPED.txt").decode().count("\n") == 4
    png = next(n for n in names if n.endswith(".png"))
    assert z.read(png).startswith(b"\x89PNG")
    zplan, zrep = plan_from_dict(json.loads(z.read(next(n for n in names if n.endswith(".json")))))
    assert validate(zplan, zrep).tours == plan.tours

    assert client.get(f"/api/plans/{pid}/exports/kmz").status_code == 404


def test_mission_json_upload_and_body(client: TestClient) -> None:
    body = {"base": [0, 0, 1], "targets": [[5, 0, 2], [0, 6, 2], [-4, -3, 2], [8, 8, 3]],
            "spray_time": 2.0, "drones": 2, "speed": 1.5, "endurance": 40.0, "name": "orchard"}
    r = upload(client, json.dumps(body), name="orchard.json")
    assert r.status_code == 201, r.text
    m = r.json()["mission"]
    assert (m["drones"], m["speed"], m["endurance"], m["name"]) == (2, 1.5, 40.0, "orchard")
    r2 = client.post("/api/missions", json=body)
    assert r2.status_code == 201 and r2.json()["mission"] == m
    # a job overrides the fleet: 3 drones, endurance 30 s per sortie
    job = plan_job(client, r2.json()["id"], drones=3, endurance=30.0)
    _, plan = stored_plan(client, job["plan_id"])
    assert plan.mission.m == 3 and all(d.endurance == 30.0 for d in plan.mission.drones)
    assert max(t for ts in plan.metrics.sortie_times for t in ts) <= 30.0 + 1e-9
    # endurance: null means unlimited
    job = plan_job(client, r2.json()["id"], endurance=None)
    assert stored_plan(client, job["plan_id"])[1].mission.drones[0].endurance is None


def test_demo_mission_and_listings(client: TestClient) -> None:
    r = client.post("/api/missions/demo", json={"n": 30, "drones": 2})
    assert r.status_code == 201 and r.json()["n"] == 30
    mid = r.json()["id"]
    assert mid in [m["id"] for m in client.get("/api/missions").json()["missions"]]
    job = plan_job(client, mid)
    plans = client.get(f"/api/plans?mission_id={mid}").json()["plans"]
    assert [p["id"] for p in plans] == [job["plan_id"]]
    assert client.get("/api/methods").json()["default"] in client.get("/api/methods").json()["methods"]


def test_delete_mission(client: TestClient) -> None:
    mid = upload(client, trees_csv(4), base="0,0,0").json()["id"]
    plan_id = plan_job(client, mid)["plan_id"]
    assert client.delete(f"/api/missions/{mid}").status_code == 204
    assert client.get(f"/api/missions/{mid}").status_code == 404
    assert client.get(f"/api/plans/{plan_id}").status_code == 404  # its plans go with it
    assert client.delete(f"/api/missions/{mid}").status_code == 404


def test_server_sent_events(client: TestClient, csv_mission: dict[str, Any]) -> None:
    job = client.post("/api/jobs", json={"mission_id": csv_mission["id"], "method": "greedy"}).json()
    events: list[tuple[str, dict[str, Any]]] = []
    with client.stream("GET", f"/api/jobs/{job['id']}/events") as r:
        assert r.headers["content-type"].startswith("text/event-stream")
        kind = None
        for line in r.iter_lines():
            if line.startswith("event: "):
                kind = line[7:]
            elif line.startswith("data: "):
                events.append((kind or "", json.loads(line[6:])))
    assert events[-1][0] == "end" and events[-1][1]["status"] == "done"
    assert all(k == "progress" for k, _ in events[:-1])
    assert events[-1][1]["plan_id"] is not None


def test_fail_drone_replan(client: TestClient, csv_mission: dict[str, Any]) -> None:
    job = plan_job(client, csv_mission["id"])
    _, plan = stored_plan(client, job["plan_id"])
    visits = [v for v in plan.schedule() if v.drone == 0]
    assert len(visits) >= 2
    t = visits[1].depart + 1e-6  # drone 0 has sprayed its first two targets
    r = client.post(f"/api/plans/{job['plan_id']}/fail", json={"drone": 0, "time": t, "method": "greedy"})
    assert r.status_code == 202, r.text
    done = wait_job(client, r.json()["id"])
    assert done["status"] == "done" and done["kind"] == "replan"
    rec, re = stored_plan(client, done["plan_id"])
    assert rec["replan"]["failed_drone"] == 0 and "simulator" in rec["replan"]["model"]
    assert list(re.routes[0].targets) == [visits[0].target, visits[1].target]
    assert sorted(rec["replan"]["kept"]) == sorted([visits[0].target, visits[1].target])
    # re-planned: every target nobody had finished spraying at t
    done_by_t = sum(v.depart <= t for v in plan.schedule())
    assert rec["replan"]["replanned"] == 12 - done_by_t
    assert rec["replan"]["completion"] >= t and rec["replan"]["latency"] >= 0
    assert sorted(t for tour in re.tours for t in tour) == list(range(12))  # validate() also checks

    r = client.post(f"/api/plans/{job['plan_id']}/fail", json={"drone": 3, "time": 1})
    assert r.status_code == 422 and r.json()["field"] == "drone"


def test_fail_the_only_drone_is_reported(client: TestClient) -> None:
    r = upload(client, trees_csv(5), base="0,0,0", drones=1)
    job = plan_job(client, r.json()["id"])
    r = client.post(f"/api/plans/{job['plan_id']}/fail", json={"drone": 0, "time": 0, "method": "greedy"})
    done = wait_job(client, r.json()["id"])
    assert done["status"] == "failed" and "only drone" in done["error"]


# errors --------------------------------------------------------------------------------
BAD_UPLOADS = [
    ("x,y,z\n1,2,3\n4,abc,6\n", "trees.csv", {"base": "0,0,0"}, "y", "row 3"),
    ("x,y\n1,2\n", "trees.csv", {"base": "0,0,0"}, "z", "missing column"),
    ("x,y,z\n1,2,3\n", "trees.csv", {}, "base", "base"),
    ("x,y,z\n1,2,3\n", "trees.csv", {"base": "1,2,x"}, "base", "not a number"),
    ("x,y,z\n1,2,3\n", "trees.xlsx", {"base": "0,0,0"}, "file", "unknown file type"),
    ('{"base": [0, 0], "targets": []}', "m.json", {}, "targets", "empty"),
    ('{"base": [0, 0], "targets": [[1, 2, "q"]]}', "m.json", {}, "targets[0][2]", "number"),
    ("x,y,z\n1,2,3\n", "trees.csv", {"base": "0,0,0", "drones": "0"}, "drones", "greater"),
    ("x,y,z\n1,2,3\n", "trees.csv", {"base": "0,0,0", "speed": "fast"}, "speed", "number"),
]


@pytest.mark.parametrize(("text", "name", "form", "field", "words"), BAD_UPLOADS)
def test_bad_uploads_are_4xx_naming_the_field(client: TestClient, text: str, name: str,
                                              form: dict[str, str], field: str, words: str) -> None:
    r = upload(client, text, name=name, **form)
    assert 400 <= r.status_code < 500, r.text
    body = r.json()
    assert body["field"] == field
    assert f"'{field}'" in body["detail"] and words in body["detail"]


def test_bad_requests_are_4xx_naming_the_field(client: TestClient, csv_mission: dict[str, Any]) -> None:
    mid = csv_mission["id"]
    cases = [
        ({"mission_id": mid, "drones": 0}, 422, "drones"),
        ({"mission_id": mid, "speed": -1}, 422, "speed"),
        ({"mission_id": mid, "method": "nosuch"}, 422, "method"),
        ({"mission_id": mid, "time_limit": 1e6}, 422, "time_limit"),
        ({"mission_id": mid, "endurance": 5.0}, 422, "endurance"),  # a tree out of range
        ({"method": "greedy"}, 422, "mission_id"),
        ({"mission_id": 99999}, 404, "mission_id"),
    ]
    for req, status, field in cases:
        r = client.post("/api/jobs", json=req)
        assert r.status_code == status, (req, r.text)
        assert r.json()["field"] == field, (req, r.json())
        assert field in r.json()["detail"] or status == 404
    r = client.post("/api/jobs", json={"mission_id": mid, "endurance": 5.0})
    assert "infeasible" in r.json()["detail"]
    r = client.post("/api/missions", json={"base": [0, 0, 0]})
    assert r.status_code == 422 and r.json()["field"] == "targets"
    r = client.post("/api/missions", content=b"{not json", headers={"content-type": "application/json"})
    assert r.status_code == 422
    assert client.get("/api/plans/424242").status_code == 404
    assert client.get("/api/jobs/424242").json()["field"] == "job_id"


def test_limits(tmp_path: Path) -> None:
    lim = Limits(max_body_bytes=20_000, max_upload_bytes=2_000, max_targets=20, max_drones=4)
    app = create_app(tmp_path / "lim.db", workers=1, limits=lim)
    with api_client(app) as c:
        big = trees_csv(120, spray=False)
        assert len(big) > 2_000
        r = upload(c, big, base="0,0,0")
        assert r.status_code == 413 and r.json()["field"] == "file"
        r = upload(c, trees_csv(30, spray=False), base="0,0,0")  # a small file, too many trees
        assert r.status_code == 422 and r.json()["field"] == "targets"
        r = c.post("/api/missions", content=b"{" + b" " * 30_000 + b"}",
                   headers={"content-type": "application/json"})
        assert r.status_code == 413 and r.json()["field"] == "body"
        r = upload(c, trees_csv(5), base="0,0,0", drones=9)
        assert r.status_code == 422 and r.json()["field"] == "drones"
        assert c.get("/api/limits").json()["max_targets"] == 20


# persistence ---------------------------------------------------------------------------
def test_persistence_across_restart(tmp_path: Path) -> None:
    db = tmp_path / "keep.db"
    with api_client(create_app(db, workers=1)) as c:
        mid = upload(c, trees_csv(9), base="0,0,0", drones=2).json()["id"]
        job = plan_job(c, mid)
        before = c.get(f"/api/plans/{job['plan_id']}").json()
        export = c.get(f"/api/plans/{job['plan_id']}/exports/csv").content
    # a crash leaves a job "running"; the next server must mark it failed, not lose it
    store = Store(db)
    crashed = store.add_job("plan", mid, {"method": "greedy"})
    store.job_started(crashed.id)
    assert store.job(crashed.id).status == RUNNING
    store.close()

    with api_client(create_app(db, workers=1)) as c:
        assert c.get(f"/api/missions/{mid}").json()["n"] == 9
        assert c.get(f"/api/jobs/{job['id']}").json()["status"] == "done"
        assert c.get(f"/api/plans/{job['plan_id']}").json() == before
        assert c.get(f"/api/plans/{job['plan_id']}/exports/csv").content == export
        lost = c.get(f"/api/jobs/{crashed.id}").json()
        assert lost["status"] == "failed" and "restart" in lost["error"]
        # and it still plans
        assert plan_job(c, mid)["status"] == "done"


# concurrency and timeouts ----------------------------------------------------------------
def test_concurrency_cap_and_queue(tmp_path: Path) -> None:
    with api_client(create_app(tmp_path / "cap.db", workers=1)) as c:
        runner = c.app.state.runner
        mid = upload(c, trees_csv(10), base="0,0,0", drones=2).json()["id"]
        ids = [c.post("/api/jobs", json={"mission_id": mid, "method": "greedy", "seed": s}).json()["id"]
               for s in range(4)]
        # the last one is queued behind a solver process that is still starting: cancel it
        r = c.post(f"/api/jobs/{ids[-1]}/cancel")
        peak = 0
        while True:
            assert c.get("/api/health").status_code == 200  # the API answers while jobs run
            peak = max(peak, runner.processes(), runner.running())
            jobs = [c.get(f"/api/jobs/{i}").json() for i in ids]
            if all(j["status"] in TERMINAL for j in jobs):
                break
            time.sleep(0.02)
        assert peak == 1
        assert [j["status"] for j in jobs[:3]] == ["done"] * 3
        # one solver process: each job starts only after the one before it finished
        for a, b in zip(jobs[:3], jobs[1:3]):
            assert b["started"] >= a["finished"]
        if r.status_code == 200:
            assert jobs[3]["status"] == "cancelled" and jobs[3]["plan_id"] is None
        else:  # it had already run
            assert r.status_code == 409 and jobs[3]["status"] == "done"
        assert c.post(f"/api/jobs/{ids[0]}/cancel").status_code == 409  # finished: nothing to cancel


def test_every_job_has_a_timeout(tmp_path: Path) -> None:
    lim = Limits(job_grace=0.0)
    with api_client(create_app(tmp_path / "slow.db", workers=1, limits=lim)) as c:
        mid = upload(c, trees_csv(8), base="0,0,0").json()["id"]
        job = plan_job(c, mid, time_limit=1e-6)  # hard limit: 1 µs of wall-clock time
        assert job["status"] == "failed" and "timed out" in job["error"]
        assert c.app.state.runner.processes() == 0  # the worker was killed


def test_limit_on_active_jobs(tmp_path: Path) -> None:
    with api_client(create_app(tmp_path / "q.db", workers=1, limits=Limits(max_active_jobs=2))) as c:
        mid = upload(c, trees_csv(6), base="0,0,0").json()["id"]
        store = c.app.state.store
        for _ in range(2):  # two jobs waiting (entered behind the runner's back)
            store.add_job("plan", mid, {"method": "greedy"})
        r = c.post("/api/jobs", json={"mission_id": mid, "method": "greedy"})
        assert r.status_code == 429 and "limit is 2" in r.json()["detail"]


# the page, the schema, the command -------------------------------------------------------
def test_page_and_schema(client: TestClient) -> None:
    r = client.get("/")
    assert r.status_code == 200 and "<svg" in r.text
    assert "default-src 'self'" in r.headers["content-security-policy"]
    static = Path(__file__).parents[1] / "src" / "sprayplan" / "web" / "static"
    for f in static.iterdir():
        text = f.read_text()
        assert client.get(f"/static/{f.name}").text == text
        # nothing is fetched from outside the server (the SVG namespace is a name, not a fetch)
        refs = re.findall(r"(?:https?:)?//[\w-]+(?:\.[\w-]+)+[^\s\"'`)]*", text)
        assert set(refs) <= {"http://www.w3.org/2000/svg"}, (f.name, refs)
        assert "@import" not in text
    schema = client.get("/openapi.json").json()
    for path in ["/api/missions", "/api/missions/upload", "/api/jobs", "/api/jobs/{job_id}/events",
                 "/api/plans/{plan_id}", "/api/plans/{plan_id}/exports/{fmt}", "/api/plans/{plan_id}/fail"]:
        assert path in schema["paths"], path


def test_allowed_hosts(tmp_path: Path) -> None:
    app = create_app(tmp_path / "h.db", workers=1, allowed_hosts=["127.0.0.1", "localhost"])
    with api_client(app, base_url="http://127.0.0.1:8000") as c:
        assert c.get("/api/health").status_code == 200
        assert c.get("/api/health", headers={"host": "rebind.example:8000"}).status_code == 400


def test_tsplib_upload(client: TestClient) -> None:
    text = (Path(__file__).parent / "data" / "tiny6.tsp").read_text()
    r = upload(client, text, name="tiny6.tsp", drones=2)
    assert r.status_code == 201, r.text
    assert r.json()["n"] == 5 and r.json()["mission"]["drones"] == 2  # node 1 is the base


def test_serve_binds_loopback_by_default() -> None:
    from sprayplan.cli import build_parser

    args = build_parser().parse_args(["serve"])
    assert (args.host, args.port) == ("127.0.0.1", 8000)


def test_serve_rejects_bad_options(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["serve", "--port", "70000"]) == 2
    assert "--port" in capsys.readouterr().err
    assert cli_main(["serve", "--workers", "0"]) == 2


def test_mission_dict_roundtrip_is_what_the_store_keeps(client: TestClient) -> None:
    m = Mission.build([1, 2, 3], [[4, 5, 6], [7, 8, 9]], drones=2, speed=3.0, spray_time=[1.0, 2.0])
    r = client.post("/api/missions", json=mission_to_dict(m))
    assert r.status_code == 201 and r.json()["mission"] == mission_to_dict(m)


def test_geo_upload_exports_flight_software_missions(client: TestClient, tmp_path: Path) -> None:
    from importlib import resources

    import jsonschema
    from pymavlink import mavwp

    from .geo_data import BASE_L93, l93_csv, survey

    text = l93_csv(survey(12, seed=3))
    r = client.post(
        "/api/missions/upload",
        files={"file": ("trees_l93.csv", text.encode(), "text/csv")},
        data={"base": ",".join(str(v) for v in BASE_L93), "drones": "2", "crs": "EPSG:2154",
              "columns": "id=tree_no,x=x_l93,y=y_l93,ground_alt=ground_z_m,height=height_m"},
    )
    assert r.status_code == 201, r.text
    job = plan_job(client, r.json()["id"], seed=1)
    assert job["status"] == "done", job
    pid = job["plan_id"]
    _, plan = stored_plan(client, pid)
    sorties = sum(len(rt.sorties) for rt in plan.routes)
    schema = json.loads(resources.files("sprayplan.export.schemas")
                         .joinpath("qgc_plan.schema.json").read_text())
    z = zipfile.ZipFile(io.BytesIO(client.get(f"/api/plans/{pid}/exports/qgc").content))
    assert len(z.namelist()) == sorties
    for name in z.namelist():
        jsonschema.validate(json.loads(z.read(name)), schema)
    z = zipfile.ZipFile(io.BytesIO(client.get(f"/api/plans/{pid}/exports/wpl").content))
    assert len(z.namelist()) == sorties
    for name in z.namelist():
        path = tmp_path / name
        path.write_bytes(z.read(name))
        assert mavwp.MAVWPLoader().load(str(path)) > 0
    gj = client.get(f"/api/plans/{pid}/exports/geojson").json()
    assert gj["type"] == "FeatureCollection"
    assert client.get(f"/api/plans/{pid}/exports/kml").text.lstrip().startswith("<?xml")


def test_local_plan_refuses_flight_software_export(client: TestClient,
                                                  csv_mission: dict[str, Any]) -> None:
    job = plan_job(client, csv_mission["id"], seed=2)
    r = client.get(f"/api/plans/{job['plan_id']}/exports/qgc")
    assert r.status_code == 422 and r.json()["field"] == "fmt"
    data = client.get(f"/api/plans/{job['plan_id']}/exports/zip").content
    assert "SKIPPED.txt" in zipfile.ZipFile(io.BytesIO(data)).namelist()


# the fleet model: presets, tanks, doses, swaps --------------------------------------------
def check_summary(rec: dict[str, Any], plan: Any) -> None:
    """The API's per-drone and per-sortie figures are the plan's own."""
    met = plan.metrics
    rows = [(s["drone"], s["sortie"]) for s in rec["sorties"]]
    assert rows == [(k, i) for k, r in enumerate(plan.routes) for i in range(len(r.sorties))]
    for s in rec["sorties"]:
        d = plan.mission.drones[s["drone"]]
        tour = plan.routes[s["drone"]].sorties[s["sortie"]]
        assert s["targets"] == len(tour)
        assert s["litres"] == pytest.approx(float(plan.mission.dose[list(tour)].sum()))
        assert s["time"] == pytest.approx(met.sortie_times[s["drone"]][s["sortie"]])
        assert s["battery"] == pytest.approx(s["time"] / d.endurance)
        assert s["tank"] == pytest.approx(s["litres"] / d.tank)
        assert s["time"] <= d.endurance - d.reserve + 1e-9 and s["litres"] <= d.tank + 1e-9
    for k, d in enumerate(rec["drones"]):
        assert d["sorties"] == len(plan.routes[k].sorties)
        assert d["litres"] == pytest.approx(sum(met.sortie_litres[k]))
        assert d["swap_time"] == pytest.approx(met.swap_time[k])
    assert rec["totals"]["litres"] == pytest.approx(plan.mission.total_dose)


def test_presets_listed(client: TestClient) -> None:
    got = client.get("/api/presets").json()["presets"]
    assert [p["key"] for p in got] == sorted(PRESETS)
    for p in got:
        assert p["drone"] == PRESETS[p["key"]].drone.to_dict() and p["sources"]


def test_preset_upload_needs_several_sorties(client: TestClient, tmp_path: Path) -> None:
    text = trees_csv(12, seed=8, spray=False)
    r = upload(client, text, base="0,-40,0", preset="t40", drones=2, dose=15, reserve=30,
               swap_time=90)
    assert r.status_code == 201, r.text
    # the web layer reads it as the library does
    path = tmp_path / "trees.csv"
    path.write_text(text)
    direct = read_mission(path, MissionOptions(base=[0, -40, 0], drones=2, preset="t40", dose=15,
                          reserve=30, swap_time=90))
    assert r.json()["mission"] == mission_to_dict(direct)
    job = plan_job(client, r.json()["id"])
    assert job["status"] == "done", job
    rec, plan = stored_plan(client, job["plan_id"])
    drones = plan.mission.drones
    assert all((d.preset, d.tank, d.endurance, d.reserve, d.swap_time) == ("t40", 40.0, 420.0, 30.0, 90.0)
               for d in drones)
    # 12 x 15 L = 180 L in 40 L tanks: at least 5 sorties, so swaps
    assert rec["totals"]["sorties"] >= 5 and rec["totals"]["swaps"] >= 3
    assert rec["totals"]["litres"] == pytest.approx(180.0)
    assert sum(d["litres"] for d in rec["drones"]) == pytest.approx(180.0)
    check_summary(rec, plan)


def test_job_overrides_keep_each_drones_figures(client: TestClient) -> None:
    body = {"base": [0, 0, 0], "targets": [[10, 0, 2], [0, 12, 2], [-9, -3, 2], [8, 8, 3], [-5, 9, 2]],
            "dose": 2.0, "fleet": [{"speed": 2.0, "endurance": 300, "tank": 5.0, "swap_time": 30},
                                   {"speed": 3.0, "endurance": 200, "tank": 3.0}]}
    mid = client.post("/api/missions", json=body).json()["id"]
    job = plan_job(client, mid, swap_time=45)
    rec, plan = stored_plan(client, job["plan_id"])
    d0, d1 = plan.mission.drones
    assert (d0.speed, d0.endurance, d0.tank, d0.swap_time) == (2.0, 300.0, 5.0, 45.0)
    assert (d1.speed, d1.endurance, d1.tank, d1.swap_time) == (3.0, 200.0, 3.0, 45.0)
    check_summary(rec, plan)
    # a null tank is unlimited; a new dose replaces the mission's
    job = plan_job(client, mid, tank=None, dose=1.5)
    _, plan = stored_plan(client, job["plan_id"])
    assert [d.tank for d in plan.mission.drones] == [None, None]
    assert plan.mission.total_dose == pytest.approx(7.5)
    assert [d.speed for d in plan.mission.drones] == [2.0, 3.0]
    # a preset replaces the drones (3 of them), speed overrides its figure
    job = plan_job(client, mid, preset="t20p", drones=3, speed=5.0)
    _, plan = stored_plan(client, job["plan_id"])
    assert [(d.preset, d.tank, d.speed) for d in plan.mission.drones] == [("t20p", 20.0, 5.0)] * 3
    # a flow rate derives spray times from the doses: 2 L at 6 L/min = 20 s
    job = plan_job(client, mid, flow_rate=6.0, climb_speed=1.5, descent_speed=2.5)
    _, plan = stored_plan(client, job["plan_id"])
    np.testing.assert_allclose(plan.mission.spray_time, 20.0)
    assert [(d.climb_speed, d.descent_speed) for d in plan.mission.drones] == [(1.5, 2.5)] * 2


def test_demo_with_preset_and_dose(client: TestClient) -> None:
    r = client.post("/api/missions/demo", json={"n": 20, "drones": 2, "preset": "t20p", "dose": 4})
    assert r.status_code == 201, r.text
    fleet = r.json()["mission"]["fleet"]
    assert [d["preset"] for d in fleet] == ["t20p", "t20p"] and fleet[0]["speed"] == 7.0
    job = plan_job(client, r.json()["id"])
    rec, plan = stored_plan(client, job["plan_id"])
    assert rec["totals"]["litres"] == pytest.approx(80.0) and rec["totals"]["sorties"] >= 4
    check_summary(rec, plan)


BAD_FLEET = [
    ({"tank": 0}, "tank"),
    ({"reserve": -1}, "reserve"),
    ({"swap_time": -5}, "swap_time"),
    ({"dose": -1}, "dose"),
    ({"climb_speed": 0}, "climb_speed"),
    ({"preset": "nosuch"}, "preset"),
    ({"endurance": 600, "reserve": 600}, "reserve"),
    ({"reserve": 10, "endurance": None}, "reserve"),
    ({"spray_time": 2, "flow_rate": 1}, "flow_rate"),
    ({"dose": 50, "tank": 20}, "tank"),  # infeasible: a dose larger than the tank
]


@pytest.mark.parametrize(("req", "field"), BAD_FLEET)
def test_bad_fleet_fields_are_4xx_naming_the_field(client: TestClient, csv_mission: dict[str, Any],
                                                   req: dict[str, Any], field: str) -> None:
    r = client.post("/api/jobs", json={"mission_id": csv_mission["id"], "method": "greedy", **req})
    assert r.status_code == 422, r.text
    assert r.json()["field"] == field and field in r.json()["detail"], r.json()


def test_bad_fleet_fields_on_upload_and_demo(client: TestClient) -> None:
    for form, field in [({"preset": "nosuch"}, "preset"), ({"tank": "abc"}, "tank"),
                        ({"dose": "-1"}, "dose"), ({"swap_time": "-1"}, "swap_time"),
                        ({"reserve": "5", "preset": "t40", "endurance": "4"}, "reserve")]:
        r = upload(client, trees_csv(4), base="0,0,0", **form)
        assert r.status_code == 422, (form, r.text)
        assert r.json()["field"] == field and f"'{field}'" in r.json()["detail"], r.json()
    for req, field in [({"preset": "x"}, "preset"), ({"swap_time": -1}, "swap_time"),
                       ({"reserve": 30}, "reserve"), ({"dose": -2}, "dose")]:
        r = client.post("/api/missions/demo", json={"n": 5, **req})
        assert r.status_code == 422, (req, r.text)
        assert r.json()["field"] == field and f"'{field}'" in r.json()["detail"], r.json()


def test_a_plan_job_bounds_within_its_time_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    """The worker's bound (for the progress gaps) gets the solve's bound share of the job's
    time limit, and the solve gets what is left, so the job as a whole keeps to its limit."""
    from types import SimpleNamespace

    from sprayplan.web import worker

    clock = iter(range(100, 10_000, 1))  # each read one second later
    monkeypatch.setattr(worker, "time", SimpleNamespace(
        perf_counter=lambda: float(next(clock)), monotonic=time.monotonic))
    seen: dict[str, Any] = {}

    def bound(mission: Any, deadline: float | None = None) -> float:
        seen["deadline"] = deadline
        return 1.0

    def solve(mission: Any, method: str, time_limit: float | None, **kw: Any) -> Any:
        seen["limit"] = time_limit
        raise RuntimeError("stop here")

    monkeypatch.setattr(worker, "lower_bound", bound)
    monkeypatch.setattr(worker, "solve", solve)
    payload = {"kind": "plan", "method": "greedy", "time_limit": 10.0,
               "mission": mission_to_dict(Mission.build([0, 0, 0], [[5, 0, 0], [0, 5, 0]], drones=1))}
    with pytest.raises(RuntimeError, match="stop here"):
        worker.run_job(None, 1, payload)  # type: ignore[arg-type]
    assert seen["deadline"] == pytest.approx(100 + worker.BOUND_SHARE * 10.0)
    assert seen["limit"] == pytest.approx(10.0 - 1.0)  # one clock read after the start
