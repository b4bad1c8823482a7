"""Batch runs on a real Dask LocalCluster: manifests, results table, resume, worker loss,
fleet sizing against brute force, campaigns in chunks."""

from __future__ import annotations

import itertools
import json
import os
import signal
import sqlite3
import threading
import time
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from sprayplan import batch  # noqa: E402
from sprayplan.batch.fleetsize import (  # noqa: E402
    charged_timeline,
    parse_counts,
    parse_duration,
)
from sprayplan.cli import main  # noqa: E402
from sprayplan.errors import InputError  # noqa: E402
from sprayplan.io import read_plan  # noqa: E402
from sprayplan.plan import Plan  # noqa: E402
from sprayplan.validate import check  # noqa: E402
from sprayplan.warmup import warm_up  # noqa: E402


def write_field(path: Path, n: int, seed: int, span: float = 40.0) -> Path:
    rng = np.random.default_rng(seed)
    rows = ["id,x,y,z"] + [f"T{i + 1},{x:.2f},{y:.2f},{z:.2f}" for i, (x, y, z) in
                           enumerate(zip(rng.uniform(0, span, n), rng.uniform(0, span, n),
                                         rng.uniform(0, 3, n)))]
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.fixture(scope="module", autouse=True)
def _compiled() -> None:
    """Compile the kernels the jobs use here, once, before any worker starts: on a fresh
    clone each worker would compile them itself (the same work twice at once), and a worker
    killed while compiling would lose it."""
    warm_up("greedy")
    warm_up("memetic", simulator=True, legs=True)


@pytest.fixture(scope="module")
def client():
    with batch.dask_client(workers=2) as c:
        yield c


@pytest.fixture
def field(tmp_path: Path) -> Path:
    return write_field(tmp_path / "trees.csv", 14, seed=3)


def _plan_json(path: Path) -> dict:
    doc = json.loads(path.read_text())
    doc.get("solver", {}).pop("runtime", None)
    return doc


# --- manifests ---------------------------------------------------------------------------

def test_csv_manifest_columns_are_plan_options(tmp_path: Path, field: Path) -> None:
    (tmp_path / "m.csv").write_text("mission;drones;spray_time;method;base\n"
                                    f"{field.name};2;1.5;greedy;0,0,0\n")
    [job] = batch.read_manifest(tmp_path / "m.csv")
    assert job.mission == str(field.resolve())
    argv = job.argv("OUT")
    assert argv[:2] == ["plan", str(field.resolve())]
    assert argv[argv.index("--drones") + 1] == "2"
    assert argv[argv.index("--spray-time") + 1] == "1.5"
    assert argv[argv.index("--base") + 1] == "0,0,0"
    assert argv[-4:] == ["--out", "OUT", "--quiet", "--no-progress"]


def test_yaml_sweep_is_the_product_of_its_lists(tmp_path: Path, field: Path) -> None:
    (tmp_path / "m.yaml").write_text(
        "defaults: {base: '0,0,0', method: greedy}\n"
        f"jobs:\n  - {{mission: {field.name}, drones: [1, 2, 3], seed: [0, 1]}}\n"
        f"  - {{id: single, mission: {field.name}, drones: 2}}\n")
    jobs = batch.read_manifest(tmp_path / "m.yaml")
    assert len(jobs) == 7
    combos = {(dict(j.options)["drones"], dict(j.options).get("seed")) for j in jobs[:6]}
    assert combos == {(str(d), str(s)) for d in (1, 2, 3) for s in (0, 1)}
    assert len({j.id for j in jobs}) == 7 and jobs[-1].id == "single"
    # ids depend only on the inputs: the same manifest gives the same ids
    assert [j.id for j in batch.read_manifest(tmp_path / "m.yaml")] == [j.id for j in jobs]


@pytest.mark.parametrize(("text", "row", "field_name"), [
    ("mission,drones,colour\ntrees.csv,2,red\n", 2, "colour"),
    ("mission,drones,out\ntrees.csv,2,x\n", 2, "out"),
    ("drones\n2\n", 2, "mission"),
    ("id,mission\na,trees.csv\na,trees.csv\n", 3, "id"),
    ("id,mission\nbad/id,trees.csv\n", 2, "id"),
])
def test_bad_manifest_names_file_row_and_field(tmp_path: Path, text: str, row: int,
                                               field_name: str) -> None:
    p = tmp_path / "m.csv"
    p.write_text(text)
    with pytest.raises(InputError) as e:
        batch.read_manifest(p)
    assert e.value.row == row and e.value.field == field_name and e.value.file == str(p)


# --- running ------------------------------------------------------------------------------

def test_batch_on_cluster_equals_serial_plan_runs(tmp_path: Path, field: Path, client) -> None:
    rows = "mission,drones,method,base,seed,spray_time\n" + "".join(
        f"{field.name},{m},greedy,0,0,0,{s},{t}\n" for m, s, t in [(1, 0, 0), (2, 1, 2), (3, 2, 1)])
    (tmp_path / "m.csv").write_text(rows.replace(",0,0,0,", ',"0,0,0",'))
    jobs = batch.read_manifest(tmp_path / "m.csv")
    res = batch.run(jobs, tmp_path / "out", client=client)
    assert res.ran == 3 and res.done == 3 and not res.failed
    for job in jobs:
        serial = tmp_path / f"serial-{job.id}"
        assert main(job.argv(serial)) == 0
        got = tmp_path / "out" / job.id
        assert (got / "plan.csv").read_bytes() == (serial / "plan.csv").read_bytes()
        assert _plan_json(got / "plan.json") == _plan_json(serial / "plan.json")
        row = next(r for r in res.rows if r.id == job.id)
        plan = read_plan(got / "plan.json")
        assert row.makespan == pytest.approx(plan.makespan)
        assert row.lower_bound == pytest.approx(plan.metrics.lower_bound)
        assert row.inputs == job.inputs
    # no temporary folder is left behind
    assert not list((tmp_path / "out").glob(".*.tmp"))


def test_failing_row_is_recorded_and_the_others_finish(tmp_path: Path, field: Path,
                                                       client) -> None:
    (tmp_path / "far.csv").write_text("x,y,z\n1,1,0\n5000,5000,0\n")
    (tmp_path / "m.yaml").write_text(
        "defaults: {base: '0,0,0', method: greedy}\n"
        f"jobs:\n  - {{id: ok, mission: {field.name}, drones: 2}}\n"
        "  - {id: missing, mission: nowhere.csv, drones: 2}\n"
        "  - {id: infeasible, mission: far.csv, drones: 1, endurance: 100}\n"
        f"  - {{id: ok2, mission: {field.name}, drones: 3}}\n")
    res = batch.run(batch.read_manifest(tmp_path / "m.yaml"), tmp_path / "out", client=client)
    by = {r.id: r for r in res.rows}
    assert by["ok"].status == by["ok2"].status == "done"
    assert by["missing"].status == "failed" and by["missing"].error.startswith("exit 2:")
    assert "nowhere.csv" in by["missing"].error and "\n" not in by["missing"].error
    assert by["infeasible"].status == "failed" and by["infeasible"].error.startswith("exit 3:")
    assert not (tmp_path / "out" / "missing").exists()
    with sqlite3.connect(tmp_path / "out" / batch.FILENAME) as db:
        assert db.execute("SELECT count(*) FROM jobs WHERE status='failed'").fetchone()[0] == 2


def test_interrupted_batch_resumes_without_redoing_finished_jobs(tmp_path: Path,
                                                                 field: Path) -> None:
    (tmp_path / "m.yaml").write_text(
        f"jobs:\n  - {{mission: {field.name}, base: '0,0,0', method: greedy, "
        "drones: [1, 2, 3, 4, 5]}\n")
    jobs = batch.read_manifest(tmp_path / "m.yaml")
    out = tmp_path / "out"

    def stop_after_two(row, done, total):
        if done == 2:
            raise KeyboardInterrupt

    first = batch.run(jobs, out, serial=True, progress=stop_after_two)
    assert first.interrupted and first.ran == 2 and len(first.rows) == 2
    stamps = {r.id: (out / r.id / "plan.json").stat().st_mtime_ns for r in first.rows}
    again = batch.run(jobs, out, serial=True)
    assert again.ran == 3 and again.skipped == 2 and again.done == 5
    assert {r.id: (out / r.id / "plan.json").stat().st_mtime_ns for r in first.rows} == stamps
    assert batch.run(jobs, out, serial=True).ran == 0


def test_killed_worker_mid_job_still_finishes_the_batch(tmp_path: Path, field: Path) -> None:
    big = write_field(tmp_path / "big.csv", 40, seed=5)
    (tmp_path / "m.yaml").write_text(
        f"jobs:\n  - {{mission: {big.name}, base: '0,0,0', time_limit: 3, drones: [2, 3, 4]}}\n")
    jobs = batch.read_manifest(tmp_path / "m.yaml")
    with batch.dask_client(workers=2) as c:
        pids = c.run(os.getpid)
        killed: list[int] = []

        def killer() -> None:
            deadline = time.time() + 120
            while time.time() < deadline and not killed:
                busy = [w for w, tasks in c.processing().items() if tasks]
                if busy:
                    time.sleep(1.5)  # mid-job
                    pid = pids.get(busy[0])
                    if pid:
                        os.kill(pid, signal.SIGKILL)
                        killed.append(pid)
                time.sleep(0.1)

        t = threading.Thread(target=killer, daemon=True)
        t.start()
        res = batch.run(jobs, tmp_path / "out", client=c)
        t.join(5)
    assert killed, "no worker was killed"
    assert res.done == 3 and not res.failed
    for r in res.rows:
        assert not check(read_plan(tmp_path / "out" / r.id / "plan.json"))


def test_corrupt_results_table_is_refused_and_left_alone(tmp_path: Path, field: Path,
                                                         capsys) -> None:
    out = tmp_path / "out"
    out.mkdir()
    junk = b"this is not a database" * 100
    (out / batch.FILENAME).write_bytes(junk)
    (tmp_path / "m.csv").write_text(f"mission,base,method\n{field.name},\"0,0,0\",greedy\n")
    with pytest.raises(InputError) as e:
        batch.run(batch.read_manifest(tmp_path / "m.csv"), out, serial=True)
    assert "results table" in str(e.value) and e.value.file == str(out / batch.FILENAME)
    assert main(["batch", str(tmp_path / "m.csv"), "--out", str(out), "--serial"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "results.sqlite" in err[0]
    assert (out / batch.FILENAME).read_bytes() == junk
    assert [p.name for p in out.iterdir()] == [batch.FILENAME]


def test_cli_batch_prints_summary_and_writes_tables(tmp_path: Path, field: Path,
                                                    capsys) -> None:
    (tmp_path / "m.csv").write_text(f"mission,base,method,drones\n{field.name},\"0,0,0\","
                                    "greedy,2\nmissing.csv,\"0,0,0\",greedy,2\n")
    code = main(["batch", str(tmp_path / "m.csv"), "--out", str(tmp_path / "out"), "--serial"])
    assert code == 1  # one job failed
    text = capsys.readouterr().out
    assert "2 jobs: 2 ran now" in text and "1 done, 1 failed" in text
    lines = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert lines[0].startswith("id,status,inputs,makespan") and len(lines) == 3


# --- fleet sizing --------------------------------------------------------------------------

def test_parsers() -> None:
    assert parse_duration("5400") == 5400
    assert parse_duration("90min") == 5400 == parse_duration("1h30m") == parse_duration("1:30")
    assert parse_duration("1.5h") == 5400 and parse_duration("1:00:30") == 3630
    assert parse_counts("3", "--batteries") == [1, 2, 3]
    assert parse_counts("4,2", "--batteries") == [2, 4]
    for bad in ("soon", "0", "-5", "1h-3m"):
        with pytest.raises(InputError):
            parse_duration(bad)


def test_charged_timeline_by_hand() -> None:
    # 3 sorties of 100 s, 60 s swaps, 1 battery charging 300 s: each wait is the charge
    assert charged_timeline([100, 100, 100], 60, 1, 300) == 100 + 300 + 100 + 300 + 100
    # 2 batteries: sortie 2 waits only the swap; sortie 3 waits for battery 1 (ready at 400)
    assert charged_timeline([100, 100, 100], 60, 2, 300) == 400 + 100
    # enough batteries: the plan's working time (sorties + swaps)
    assert charged_timeline([100, 50, 70], 60, 3, 300) == 100 + 60 + 50 + 60 + 70
    assert charged_timeline([], 60, 1, 300) == 0.0


def _brute_force_makespan(plan: Plan) -> float:
    """The optimal makespan of plan.mission over every assignment, order and sortie cut."""
    mission = plan.mission
    n, m = mission.n, mission.m
    best = np.inf
    for owner in itertools.product(range(m), repeat=n):
        per = [[t for t in range(n) if owner[t] == k] for k in range(m)]
        options = []
        for k in range(m):
            mine = []
            for perm in itertools.permutations(per[k]):
                for cuts in itertools.product([False, True], repeat=max(0, len(perm) - 1)):
                    sorties, cur = [], [perm[0]] if perm else []
                    for t, cut in zip(perm[1:], cuts):
                        if cut:
                            sorties.append(cur)
                            cur = []
                        cur.append(t)
                    if cur:
                        sorties.append(cur)
                    mine.append(sorties)
            options.append(mine or [[]])
        for combo in itertools.product(*options):
            cand = Plan.from_sorties(mission, [[tuple(s) for s in c] for c in combo])
            if cand.makespan < best and not check(cand):
                best = cand.makespan
    return float(best)


def test_fleet_size_returns_the_brute_force_smallest_fleet(tmp_path: Path, capsys) -> None:
    field = tmp_path / "tiny.csv"
    field.write_text("id,x,y,z\nA,30,5,0\nB,35,40,2\nC,-20,30,1\nD,5,60,0\n")
    out = tmp_path / "fs"
    argv = ["fleet-size", str(field), "--base", "0,0,0", "--presets", "t40,t20p",
            "--max-drones", "3", "--batteries", "1", "--charge-time", "0", "--dose", "8",
            "--time-limit", "1", "--serial", "--out", str(out)]
    assert main(argv) == 0
    optimum = {}
    for preset in ("t40", "t20p"):
        for k in (1, 2, 3):
            plan = read_plan(out / f"{preset}-x{k}" / "plan.json")
            optimum[(preset, k)] = _brute_force_makespan(plan)
            assert plan.makespan == pytest.approx(optimum[(preset, k)], rel=1e-9)
    values = sorted(set(round(v, 6) for v in optimum.values()))
    gaps = [(b - a, (a + b) / 2) for a, b in itertools.pairwise(values)]
    deadline = max(gaps)[1]
    ok = [(k, optimum[(p, k)], p) for (p, k) in optimum if optimum[(p, k)] <= deadline]
    expected = min(ok)
    capsys.readouterr()
    assert main([*argv, "--deadline", f"{deadline:.3f}"]) == 0
    doc = json.loads((out / "fleet-size.json").read_text())
    best = doc["smallest"]
    assert (best["preset"], best["drones"]) == (expected[2], expected[0])
    assert "<- smallest fleet that meets the deadline" in capsys.readouterr().out
    assert (out / "fleet-size.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a second run resumes: nothing is planned again
    stamp = (out / "t40-x1" / "plan.json").stat().st_mtime_ns
    assert main([*argv, "--deadline", "1h"]) == 0
    assert (out / "t40-x1" / "plan.json").stat().st_mtime_ns == stamp


# --- campaigns ------------------------------------------------------------------------------

def test_campaign_on_cluster_equals_serial(tmp_path: Path, field: Path, client) -> None:
    from sprayplan.batch.campaign import campaign_on_cluster
    from sprayplan.sim import campaign

    assert main(["plan", str(field), "--base", "0,0,0", "--drones", "3", "--method", "greedy",
                 "--endurance", "200", "--out", str(tmp_path / "p"), "--quiet"]) == 0
    plan = read_plan(tmp_path / "p" / "plan.json")
    kw = dict(budget=30.0, rounds=5)  # the rounds bound the work: no wall-clock cut
    serial = campaign(plan, 24, 7, **kw).to_dict()
    spread = campaign_on_cluster(plan, 24, 7, client, chunk=5, **kw).to_dict()
    for key in ("wall_time", "latency_p50", "latency_p95", "latency_max", "latency_mean"):
        serial.pop(key)
        spread.pop(key)
    assert spread == serial
