"""The server under attack and abuse: cross-site requests, exposure off loopback, memory
bombs, jobs that cannot be saved, out-of-range ids, the OpenAPI contract (schemathesis)
and a real cross-origin page in Chromium."""

from __future__ import annotations

import csv
import io
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("fastapi")
from fastapi.testclient import TestClient

from sprayplan.cli import main as cli_main
from sprayplan.errors import InputError
from sprayplan.formats import safe_cell
from sprayplan.io import parse_mission_json
from sprayplan.io.mission_json import json_depth
from sprayplan.web import Limits, create_app
from sprayplan.web.security import COOKIE, host_name, is_loopback

from .web_cases import CSRF, served, upload, wait_job

TREES = "id,x,y,z,spray_time\n" + "\n".join(
    f"T{i},{x},{y},2,1" for i, (x, y) in enumerate([(5, 10), (12, 14), (-8, 9), (-15, 20),
                                                    (2, 25), (20, 5)])) + "\n"


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory):
    app = create_app(tmp_path_factory.mktemp("sec") / "sec.db", workers=1)
    with TestClient(app, headers=CSRF) as c:
        yield c


@pytest.fixture(scope="module")
def mission_id(client: TestClient) -> int:
    r = upload(client, TREES, base="0,0,0", drones=2)
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


# cross-site requests -----------------------------------------------------------------------
def test_changes_need_the_custom_header(client: TestClient, mission_id: int) -> None:
    bare = TestClient(client.app)  # no X-Sprayplan header, as a cross-site form or no-cors fetch
    n_before = len(client.get("/api/missions").json()["missions"])
    r = bare.post("/api/missions/upload", files={"file": ("t.csv", TREES, "text/csv")},
                  data={"base": "0,0,0", "name": "planted"})
    assert r.status_code == 403 and r.json()["field"] == "X-Sprayplan"
    assert bare.post("/api/jobs/1/cancel").status_code == 403
    assert bare.delete(f"/api/missions/{mission_id}").status_code == 403
    assert bare.post("/api/jobs", json={"mission_id": mission_id}).status_code == 403
    assert len(client.get("/api/missions").json()["missions"]) == n_before
    assert bare.get("/api/missions").status_code == 200  # reading needs nothing


@pytest.mark.parametrize("headers", [
    {"Origin": "http://attacker.example"},
    {"Origin": "null"},
    {"Origin": "http://testserver:9999"},
    {"Sec-Fetch-Site": "cross-site"},
    {"Sec-Fetch-Site": "same-site"},
])
def test_other_origins_are_refused(client: TestClient, mission_id: int,
                                   headers: dict[str, str]) -> None:
    r = client.post("/api/missions/demo", json={"n": 5}, headers=headers)
    assert r.status_code == 403 and r.json()["field"] == "Origin"


def test_same_origin_is_accepted(client: TestClient) -> None:
    r = client.post("/api/missions/demo", json={"n": 5},
                    headers={"Origin": "http://testserver", "Sec-Fetch-Site": "same-origin"})
    assert r.status_code == 201, r.text


# Host check and access token -----------------------------------------------------------------
@pytest.mark.parametrize(("host", "loop"), [("127.0.0.1", True), ("127.0.0.2", True),
                                            ("::1", True), ("[::1]", True), ("localhost", True),
                                            ("0.0.0.0", False), ("192.168.1.5", False),
                                            ("::", False), ("example.org", False)])
def test_is_loopback(host: str, loop: bool) -> None:
    assert is_loopback(host) is loop


def test_host_names() -> None:
    assert host_name("[::1]:8000") == "::1"
    assert host_name("127.0.0.1:80") == "127.0.0.1"
    assert host_name("Example.ORG") == "example.org"
    assert host_name("::1") is None and host_name("") is None


@pytest.mark.parametrize("base", ["http://127.0.0.1:20001", "http://[::1]:20001",
                                  "http://127.0.0.7:20001", "http://localhost:20001"])
def test_host_check_on_every_loopback_address(tmp_path: Path, base: str) -> None:
    app = create_app(tmp_path / "h.db", workers=1, allowed_hosts=[])
    with TestClient(app, base_url=base, headers=CSRF) as c:
        assert c.get("/api/health").status_code == 200
        for evil in ("attacker.example", "attacker.example:20001", "127.0.0.1.nip.io", "[::1"):
            r = c.get("/api/health", headers={"host": evil})
            assert r.status_code == 400 and r.json()["field"] == "Host", evil


def test_token_is_required_off_loopback(tmp_path: Path) -> None:
    token = "s3cret-token-0123456789"
    app = create_app(tmp_path / "t.db", workers=1, token=token)
    with TestClient(app, headers=CSRF) as c:
        for path in ("/api/health", "/api/missions", "/", "/openapi.json"):
            r = c.get(path)
            assert r.status_code == 401 and r.json()["field"] == "Authorization", path
        assert c.get("/api/health", headers={"Authorization": "Bearer wrong-token-0123456"}
                     ).status_code == 401
        auth = {"Authorization": f"Bearer {token}"}
        assert c.get("/api/health", headers=auth).status_code == 200
        assert c.post("/api/missions/demo", json={"n": 4}, headers=auth).status_code == 201
        # the one-time link sets the session cookie, then works no more
        code = app.state.tokens.new_code()
        r = c.get(f"/login/{code}", follow_redirects=False)
        assert r.status_code == 303 and r.headers["location"] == "/"
        cookie = r.headers["set-cookie"]
        assert cookie.startswith(f"{COOKIE}=") and "HttpOnly" in cookie
        assert "samesite=strict" in cookie.lower() and token not in cookie
        assert c.get("/api/health").status_code == 200  # the client keeps the cookie
        assert c.get("/").status_code == 200
        c.cookies.clear()
        assert c.get(f"/login/{code}", follow_redirects=False).status_code == 403
        assert c.get("/api/health").status_code == 401
        # a new link, asked for with the token
        url = c.post("/api/login-link", headers=auth).json()["url"]
        assert c.get(url).status_code == 200 and c.get("/api/health").status_code == 200


def test_serve_off_loopback_warns_and_prints_a_token(monkeypatch: pytest.MonkeyPatch,
                                                     tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    uvicorn = pytest.importorskip("uvicorn")
    seen: dict[str, Any] = {}

    def fake_run(self: Any) -> None:  # nothing is bound: the app is inspected instead
        seen["app"] = self.config.app

    monkeypatch.setattr(uvicorn.Server, "run", fake_run)
    assert cli_main(["serve", "--host", "0.0.0.0", "--port", "20417", "--db",
                     str(tmp_path / "a.db"), "--workers", "1"]) == 0
    err = capsys.readouterr().err
    assert "WARNING" in err and "other machines" in err
    token = err.split("access token (shown once): ")[1].split()[0]
    link = err.split("open http://0.0.0.0:20417")[1].split()[0]
    assert len(token) >= 32 and link.startswith("/login/")
    with TestClient(seen["app"], headers=CSRF) as c:
        assert c.get("/api/health").status_code == 401
        assert c.get("/api/health", headers={"Authorization": f"Bearer {token}",
                                             "Host": "farm.example"}).status_code == 200
        assert c.get(link).status_code == 200 and c.get("/api/health").status_code == 200

    tf = tmp_path / "token"
    tf.write_text("from-a-file-0123456789\n")
    assert cli_main(["serve", "--host", "::", "--port", "20418", "--db", str(tmp_path / "b.db"),
                     "--token-file", str(tf)]) == 0
    err = capsys.readouterr().err
    assert "WARNING" in err and "from-a-file" not in err and "/login/" in err
    with TestClient(seen["app"]) as c:
        assert c.get("/api/health", headers={"Authorization": "Bearer from-a-file-0123456789"}
                     ).status_code == 200
    tf.write_text("short")
    assert cli_main(["serve", "--host", "0.0.0.0", "--token-file", str(tf)]) == 2
    assert "--token-file" in capsys.readouterr().err


def test_serve_help_warns(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        cli_main(["serve", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "WARNING" in out and "--token-file" in out and "Bearer" in out


# memory bombs and nesting -------------------------------------------------------------------
BOMBS = [
    ({"base": [0, 0], "targets": [[1, 2]], "drones": 10**9}, "drones"),
    ({"base": [0, 0], "targets": [[1, 2]], "fleet": [{"count": 10**9}]}, "fleet[0].count"),
    ({"base": [0, 0], "targets": [[1, 2]], "fleet": [{}, {"count": 70}]}, "fleet[1].count"),
]


@pytest.mark.parametrize(("body", "field"), BOMBS)
def test_memory_bombs_are_refused_at_once(client: TestClient, body: dict[str, Any],
                                          field: str) -> None:
    for send in ("json", "upload"):
        t0 = time.perf_counter()
        if send == "json":
            r = client.post("/api/missions", json=body)
        else:
            r = upload(client, json.dumps(body), name="bomb.json")
        elapsed = time.perf_counter() - t0
        assert r.status_code == 422 and r.json()["field"] == field, r.text
        assert f"'{field}'" in r.json()["detail"]
        assert elapsed < 0.1, (send, elapsed)


def test_memory_bomb_inside_an_uploaded_plan(client: TestClient) -> None:
    doc = {"format": "sprayplan.plan/1", "mission": {"base": [0, 0], "targets": [[1, 2]],
                                                     "drones": 10**9}}
    r = upload(client, json.dumps(doc), name="plan.json")
    assert r.status_code == 422 and r.json()["field"] == "mission.drones"


def test_a_csv_with_too_many_rows_is_refused_unread(tmp_path: Path) -> None:
    lim = Limits(max_targets=50)
    with TestClient(create_app(tmp_path / "c.db", workers=1, limits=lim), headers=CSRF) as c:
        rows = "x,y,z\n" + "\n".join(f"{i},{i},1" for i in range(51)) + "\n\n\n"
        r = upload(c, rows, base="0,0,0")
        assert r.status_code == 422 and r.json()["field"] == "targets" and "51 rows" in r.text
        ok = "x,y,z\n" + "\n".join(f"{i},{i},1" for i in range(50)) + "\n\n\n\n"
        assert upload(c, ok, base="0,0,0").status_code == 201


def test_library_reader_checks_counts_first() -> None:
    t0 = time.perf_counter()
    with pytest.raises(InputError) as e:
        parse_mission_json('{"base": [0, 0], "targets": [[1, 2]], "drones": 1000000000}', "m.json")
    assert time.perf_counter() - t0 < 0.1
    assert e.value.field == "drones" and e.value.file == "m.json"


def test_json_depth() -> None:
    assert json_depth('{"a": "[[[{", "b": [[1], {"c": [2]}], "d": "\\"[["}') == 4
    assert json_depth("[1, 2]") == 1 and json_depth("3") == 0
    deep = "[" * 200_000 + "]" * 200_000
    assert json_depth(deep) == 200_000
    with pytest.raises(InputError, match="nested deeper"):
        parse_mission_json(deep, "deep.json")


def test_deep_json_is_refused_not_a_recursion_error(client: TestClient) -> None:
    deep = "[" * 200_000 + "]" * 200_000
    r = client.post("/api/missions", content=deep.encode(),
                    headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.json()["field"] == "body"
    r = client.post("/api/jobs", content=b'{"mission_id": ' + deep.encode() + b"}",
                    headers={"content-type": "application/json"})
    assert r.status_code == 422
    r = upload(client, deep, name="deep.json")
    assert r.status_code == 422 and "nested deeper" in r.json()["detail"]


# values that would overflow, jobs that cannot be saved ------------------------------------------
@pytest.mark.parametrize(("body", "field"), [
    ({"base": [1e308, 0], "targets": [[1, 2]]}, "base"),
    ({"base": [0, 0], "targets": [[1, 2], [2e7, 0]]}, "targets[1]"),
    ({"base": [0, 0], "targets": [[1, 2]], "spray_time": 1e308}, "spray_time[0]"),
    ({"base": [0, 0], "targets": [[1, 2]], "speed": 1e-300}, "speed"),
    ({"base": [0, 0], "targets": [[1, 2]], "dose": 1e300}, "dose[0]"),
    ({"base": [0, 0], "targets": [[1, 2]], "fleet": [{"swap_time": 1e308}]}, "swap_time"),
])
def test_absurd_values_are_refused_at_input(client: TestClient, body: dict[str, Any],
                                            field: str) -> None:
    r = client.post("/api/missions", json=body)
    assert r.status_code == 422 and r.json()["field"] == field, r.text
    r = upload(client, json.dumps(body), name="m.json")
    assert r.status_code == 422 and r.json()["field"] == field, r.text


def test_absurd_base_on_csv_upload_and_non_finite_json(client: TestClient) -> None:
    r = upload(client, TREES, base="1e308,0,0")
    assert r.status_code == 422 and r.json()["field"] == "base"
    r = client.post("/api/missions", content=b'{"base": [NaN, 0], "targets": [[1, 2]]}',
                    headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.json()["field"] == "base[0]"
    r = client.post("/api/missions/demo", content=b'{"n": 5, "speed": Infinity}',
                    headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.json()["field"] == "speed"


def test_job_overrides_are_bounded(client: TestClient, mission_id: int) -> None:
    for req, field in [({"spray_time": 1e308}, "spray_time"), ({"speed": 1e-300}, "speed"),
                       ({"swap_time": 1e308}, "swap_time"), ({"dose": False}, "dose"),
                       ({"seed": 2**64}, "seed"), ({"drones": 2.0}, "drones"),
                       ({"flow_rate": 1e-9, "dose": 1.0}, "spray_time[0]")]:
        r = client.post("/api/jobs", json={"mission_id": mission_id, "method": "greedy", **req})
        assert r.status_code == 422 and r.json()["field"] == field, (req, r.text)


def test_a_failure_saving_the_plan_still_ends_the_job(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    app = create_app(tmp_path / "f.db", workers=1)
    store = app.state.store
    with TestClient(app, headers=CSRF) as c:
        mid = upload(c, TREES, base="0,0,0").json()["id"]

        def broken(*a: Any, **k: Any) -> Any:
            raise OSError("disk full")

        monkeypatch.setattr(store, "add_plan_for_job", broken)
        job = c.post("/api/jobs", json={"mission_id": mid, "method": "greedy"}).json()
        done = wait_job(c, job["id"])
        assert done["status"] == "failed" and "cannot save the plan" in done["error"]
        assert store.job(job["id"]).status == "failed" and store.count_active_jobs() == 0
        monkeypatch.undo()

        # the database refuses the end itself for a while: the API shows it ended anyway,
        # a new job may take its slot, and the database gets the end once it takes writes
        real = store.job_finished
        broken_db = {"on": True}

        def flaky(*a: Any, **k: Any) -> Any:
            if broken_db["on"]:
                raise OSError("database is locked")
            return real(*a, **k)

        job = c.post("/api/jobs", json={"mission_id": mid, "method": "memetic",
                                        "time_limit": 30}).json()
        while c.get(f"/api/jobs/{job['id']}").json()["status"] != "running":
            time.sleep(0.05)
        monkeypatch.setattr(store, "job_finished", flaky)
        r = c.post(f"/api/jobs/{job['id']}/cancel")
        assert r.status_code == 200 and r.json()["status"] == "cancelled"
        assert store.job(job["id"]).status == "running"  # not saved yet
        assert c.get(f"/api/jobs/{job['id']}").json()["status"] == "cancelled"
        assert store.count_active_jobs() - app.state.runner.unsaved() == 0
        broken_db["on"] = False
        deadline = time.monotonic() + 10
        while store.job(job["id"]).status != "cancelled" and time.monotonic() < deadline:
            time.sleep(0.05)
        assert store.job(job["id"]).status == "cancelled"
        assert app.state.runner.unsaved() == 0


def test_progress_with_infinities_is_saved(tmp_path: Path) -> None:
    app = create_app(tmp_path / "p.db", workers=1)
    store = app.state.store
    mid = store.add_mission({"targets": [[0, 0, 0]], "drones": 1, "base": [0, 0, 0]}, "t").id
    job = store.add_job("plan", mid, {})
    store.job_progress(job.id, {"best": math.inf, "gap": math.nan, "lb": [1.0, -math.inf]})
    assert store.job(job.id).progress == {"best": None, "gap": None, "lb": [1.0, None]}


# ids, the contract, headers, exports, the queue --------------------------------------------------
def test_huge_ids_are_422_not_500(client: TestClient) -> None:
    for path in ("/api/jobs/{}", "/api/plans/{}", "/api/missions/{}", "/api/plans/{}/exports/csv",
                 "/api/jobs/{}/events"):
        r = client.get(path.format(2**63))
        assert r.status_code == 422, (path, r.text)
        assert client.get(path.format(2**63 - 1)).status_code == 404, path
    assert client.post(f"/api/jobs/{2**64}/cancel").status_code == 422
    assert client.delete(f"/api/missions/{2**63}").status_code == 422
    assert client.get(f"/api/plans?mission_id={2**63}").status_code == 422
    assert client.get("/api/jobs?limit=0").status_code == 422
    assert client.get("/api/jobs?status=nosuch").status_code == 422
    assert client.post("/api/jobs", json={"mission_id": 2**63}).json()["field"] == "mission_id"


def test_schema_documents_the_error_bodies(client: TestClient) -> None:
    schema = client.get("/openapi.json").json()
    err = schema["components"]["schemas"]["ErrorBody"]
    assert err["properties"]["detail"]["type"] == "string"
    assert "HTTPValidationError" not in schema["components"]["schemas"]
    paths = schema["paths"]
    for path, method, codes in [("/api/jobs/{job_id}", "get", {"404", "422"}),
                                ("/api/jobs/{job_id}/cancel", "post", {"403", "404", "409"}),
                                ("/api/jobs", "post", {"403", "404", "422", "429"}),
                                ("/api/missions/{mission_id}", "delete", {"404", "409"}),
                                ("/api/plans/{plan_id}/fail", "post", {"404", "429"})]:
        responses = paths[path][method]["responses"]
        assert codes <= set(responses), (path, set(responses))
        ref = responses["404" if "404" in codes else "422"]["content"]["application/json"]
        assert ref["schema"]["$ref"].endswith("/ErrorBody")
    # and an error body is what the schema says
    body = client.get("/api/jobs/424242").json()
    assert set(body) <= set(err["properties"]) and isinstance(body["detail"], str)


def test_nosniff_everywhere(client: TestClient) -> None:
    bare = TestClient(client.app)
    for r in (client.get("/"), client.get("/static/app.js"), client.get("/api/health"),
              client.get("/api/jobs/424242"), client.get("/nosuch"),
              bare.post("/api/missions/demo", json={}),
              client.post("/api/missions", content=b"{", headers={"content-type": "application/json"})):
        assert r.headers.get("x-content-type-options") == "nosniff", (r.request.url, r.status_code)


def test_csv_cells_cannot_run_as_formulas(client: TestClient) -> None:
    evil = ["=HYPERLINK(\"http://x\")", "+1+2", "-2+3", "@SUM(A1)", "plain"]
    text = "id,x,y,z\n" + "\n".join(f'"{i.replace(chr(34), chr(34) * 2)}",{k},{-k},1'
                                   for k, i in enumerate(evil, 1)) + "\n"
    mid = upload(client, text, base="0,0,0").json()["id"]
    job = client.post("/api/jobs", json={"mission_id": mid, "method": "greedy"}).json()
    done = wait_job(client, job["id"])
    assert done["status"] == "done", done
    rows = list(csv.DictReader(io.StringIO(
        client.get(f"/api/plans/{done['plan_id']}/exports/csv").text)))
    ids = {r["target"] for r in rows}  # plan.csv names each target by its id
    assert ids == {"'" + i for i in evil[:4]} | {"plain"}
    assert all(float(r["y"]) < 0 for r in rows)  # negative numbers are left as numbers
    for cell in ("-1.5", "+3", "1e-3", "-.5"):
        assert safe_cell(cell) == cell
    assert safe_cell("-x") == "'-x" and safe_cell("\t=1") == "'\t=1"


def test_queued_jobs_show_their_position(tmp_path: Path) -> None:
    with TestClient(create_app(tmp_path / "q.db", workers=1), headers=CSRF) as c:
        mid = upload(c, TREES, base="0,0,0").json()["id"]
        ids = [c.post("/api/jobs", json={"mission_id": mid, "method": "memetic",
                                         "time_limit": 20, "seed": s}).json()["id"]
               for s in range(4)]
        jobs = [c.get(f"/api/jobs/{i}").json() for i in ids]
        queued = [j for j in jobs if j["status"] == "queued"]
        assert len(queued) >= 3
        assert [j["queue_position"] for j in queued] == list(range(1, len(queued) + 1))
        assert all(j["queue_position"] is None for j in jobs if j["status"] != "queued")
        c.post(f"/api/jobs/{queued[0]['id']}/cancel")
        after = [c.get(f"/api/jobs/{j['id']}").json()["queue_position"] for j in queued[1:]]
        assert after == list(range(1, len(queued)))
        for i in ids:
            c.post(f"/api/jobs/{i}/cancel")


# the contract under fuzzing -------------------------------------------------------------------
def _fuzz(strategy: Any, examples: int, excluded: list[Any], counts: dict[str, int]) -> Any:
    from hypothesis import HealthCheck, Phase, given, settings

    @given(case=strategy)
    @settings(max_examples=examples, deadline=None, database=None,
              phases=[Phase.explicit, Phase.generate], suppress_health_check=list(HealthCheck))
    def run(case: Any) -> None:
        label = case.operation.label
        counts[label] = counts.get(label, 0) + 1
        case.call_and_validate(headers=CSRF, excluded_checks=excluded)

    return run


def test_schemathesis_finds_no_5xx_and_no_schema_violation(tmp_path: Path) -> None:
    """About 200 generated requests (valid and invalid) over every operation, checked for
    5xx, undocumented status codes, content types, headers and bodies against the schema,
    and that invalid requests are refused. Not checked: that every schema-valid request is
    accepted (a job on an infeasible fleet is a 422 that no JSON schema can foresee), and
    the refusal of invalid mission files (the file format also reads numbers written as
    strings, as CSV cells are)."""
    schemathesis = pytest.importorskip("schemathesis")
    from hypothesis.errors import Unsatisfiable
    from schemathesis.python import asgi
    from schemathesis.specs.openapi.checks import negative_data_rejection, positive_data_acceptance

    app = create_app(tmp_path / "fuzz.db", workers=1, allowed_hosts=["testserver"],
                     limits=Limits(default_time_limit=0.2, max_time_limit=1.0, max_active_jobs=8))
    with TestClient(app, headers=CSRF) as c:  # something to find: a mission, a plan, a job
        mid = upload(c, TREES, base="0,0,0").json()["id"]
        wait_job(c, c.post("/api/jobs", json={"mission_id": mid, "method": "greedy"}).json()["id"])
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
    failures: list[str] = []
    counts: dict[str, int] = {}
    t0 = time.monotonic()
    for op in (r.ok() for r in schema.get_all_operations()):
        for mode, examples in (("positive", 10), ("negative", 4)):

            excluded = [positive_data_acceptance]
            if op.label == "POST /api/missions":
                excluded.append(negative_data_rejection)
            run = _fuzz(op.as_strategy(generation_mode=schemathesis.GenerationMode(mode)),
                        examples, excluded, counts)
            try:
                run()
            except Unsatisfiable:  # nothing to make invalid: an operation without parameters
                assert mode == "negative", op.label
            except Exception as e:  # collect, go on (as --continue-on-failure)
                failures.append(f"{op.label} ({mode}): {str(e)[:1500]}")
    asgi.shutdown_lifespans()
    assert sum(counts.values()) >= 150, counts
    assert time.monotonic() - t0 < 120
    assert not failures, "\n\n".join(failures[:10])


def test_the_stored_mission_is_unchanged_by_the_checks(client: TestClient) -> None:
    body = {"base": [0, 0, 0], "targets": [[1, 2, 3], [9.99e6, 0, 0]], "drones": 2}
    r = client.post("/api/missions", json=body)
    assert r.status_code == 201, r.text
    assert np.allclose(r.json()["mission"]["targets"], [[1, 2, 3], [9.99e6, 0, 0]])


# a real cross-origin page in Chromium ---------------------------------------------------------
CHROMIUM = "/usr/bin/chromium"

ATTACK = """<!doctype html><meta charset="utf-8"><title>another site</title>
<script>
async function attack(target, jobId) {
  const out = {};
  async function send(name, url, init) {
    try { const r = await fetch(url, init); out[name] = r.type === "opaque" ? "opaque" : r.status; }
    catch (e) { out[name] = "blocked"; }
  }
  const form = new FormData();
  form.append("file", new Blob(["x,y,z\\n1,2,3\\n"], { type: "text/csv" }), "planted.csv");
  form.append("base", "0,0,0");
  form.append("name", "planted-by-another-site");
  await send("upload", target + "/api/missions/upload", { method: "POST", mode: "no-cors", body: form });
  await send("cancel", target + `/api/jobs/${jobId}/cancel`, { method: "POST", mode: "no-cors" });
  // a custom header is dropped in no-cors mode, and needs a preflight (never granted) in cors mode
  await send("cancel_header_nocors", target + `/api/jobs/${jobId}/cancel`,
             { method: "POST", mode: "no-cors", headers: { "X-Sprayplan": "1" } });
  await send("cancel_header_cors", target + `/api/jobs/${jobId}/cancel`,
             { method: "POST", headers: { "X-Sprayplan": "1" } });
  await send("json", target + "/api/missions", { method: "POST", mode: "no-cors",
             headers: { "Content-Type": "text/plain", "X-Sprayplan": "1" },
             body: JSON.stringify({ name: "planted-by-another-site", base: [0, 0], targets: [[1, 2]] }) });
  return out;
}
</script>
<form id="f" method="post" enctype="multipart/form-data"><input name="base" value="0,0,0"></form>
"""


@pytest.fixture(scope="module")
def live_server(tmp_path_factory: pytest.TempPathFactory):
    pytest.importorskip("httpx")
    with served(tmp_path_factory.mktemp("xorigin")) as url:
        yield url


@pytest.fixture()
def attacker_site(tmp_path: Path):
    """A page on another origin (``localhost`` on another port: another site, too)."""
    import http.server
    import threading

    (tmp_path / "attack.html").write_text(ATTACK)

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def __init__(self, *a: Any, **k: Any) -> None:
            super().__init__(*a, directory=str(tmp_path), **k)

        def log_message(self, *a: Any) -> None:
            pass

    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    thread = threading.Thread(target=srv.serve_forever, daemon=True)
    thread.start()
    yield f"http://localhost:{srv.server_address[1]}/attack.html"
    srv.shutdown()
    srv.server_close()


def test_a_cross_origin_page_can_neither_create_nor_cancel(live_server: str,
                                                            attacker_site: str) -> None:
    import os

    on_ci = os.environ.get("CI", "").lower() not in ("", "0", "false", "no")
    if not Path(CHROMIUM).exists():
        if on_ci:
            pytest.fail(f"{CHROMIUM} is absent, and CI is set: this test must run on CI")
        pytest.skip(f"{CHROMIUM} is absent (apt-get install chromium; .ci/run installs it)")
    import httpx
    import playwright.sync_api as playwright_api

    api = httpx.Client(base_url=live_server, headers=CSRF, timeout=30)
    mid = api.post("/api/missions/upload", files={"file": ("t.csv", TREES, "text/csv")},
                   data={"base": "0,0,0"}).json()["id"]
    job = api.post("/api/jobs", json={"mission_id": mid, "method": "memetic",
                                      "time_limit": 60}).json()
    deadline = time.monotonic() + 60
    while api.get(f"/api/jobs/{job['id']}").json()["status"] != "running":
        assert time.monotonic() < deadline
        time.sleep(0.1)
    n_missions = len(api.get("/api/missions").json()["missions"])

    def planted() -> list[Any]:
        return [m for m in api.get("/api/missions").json()["missions"]
                if m["name"] == "planted-by-another-site"]

    with playwright_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                                    args=["--no-sandbox", "--disable-gpu", "--no-first-run",
                                          "--disable-background-networking", "--disable-sync"])
        try:
            page = browser.new_page()
            page.goto(attacker_site)
            out = page.evaluate("([t, j]) => attack(t, j)", [live_server, job["id"]])
            # the no-cors requests did leave the browser (opaque answers), the cors one not
            assert out["upload"] == "opaque" and out["cancel"] == "opaque", out
            assert out["cancel_header_cors"] == "blocked", out
            # a plain HTML form posted from the other site, as a navigation
            page.evaluate("([t, j]) => { const f = document.getElementById('f');"
                          " f.action = `${t}/api/jobs/${j}/cancel`; f.submit(); }",
                          [live_server, job["id"]])
            page.wait_for_url(f"{live_server}/api/jobs/{job['id']}/cancel")
            assert "cross-origin request refused" in page.content()
            time.sleep(0.5)
            assert planted() == []
            assert len(api.get("/api/missions").json()["missions"]) == n_missions
            assert api.get(f"/api/jobs/{job['id']}").json()["status"] == "running"

            # the control: the same requests from the server's own page do act
            own = browser.new_page()
            own.goto(live_server + "/")
            res = own.evaluate("async ([j]) => { const form = new FormData();"
                               " form.append('file', new Blob(['x,y,z\\n1,2,3\\n']), 'p.csv');"
                               " form.append('base', '0,0,0');"
                               " form.append('name', 'planted-by-another-site');"
                               " const h = {'X-Sprayplan': '1'};"
                               " const a = await fetch('/api/missions/upload', {method: 'POST',"
                               " body: form, headers: h});"
                               " const b = await fetch(`/api/jobs/${j}/cancel`, {method: 'POST',"
                               " headers: h}); return [a.status, b.status]; }", [job["id"]])
            assert res == [201, 200], res
            assert len(planted()) == 1
            assert api.get(f"/api/jobs/{job['id']}").json()["status"] == "cancelled"
        finally:
            browser.close()
            api.post(f"/api/jobs/{job['id']}/cancel")
            api.close()
