"""The command line never loses a found plan and never leaves half an output behind:
Ctrl-C keeps the best plan, bad --out folders fail before the solve, in one line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sprayplan.cli import main
from sprayplan.io import read_plan
from sprayplan.io.output_set import output_set


def run(args, capsys):
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def _trees(tmp_path: Path, n: int = 12) -> Path:
    p = tmp_path / "trees.csv"
    p.write_text("id,x,y,z\n" + "".join(f"t{i + 1},{i % 4 * 5},{i // 4 * 5},1\n"
                                        for i in range(n)))
    return p


def _start(args: list[str]) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "sprayplan.cli", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(proc: subprocess.Popen[str], words: str, timeout: float = 240.0) -> list[str]:
    """Read stderr lines until one contains ``words`` (the process is still running)."""
    seen: list[str] = []
    t0 = time.monotonic()
    assert proc.stderr is not None
    while time.monotonic() - t0 < timeout:
        line = proc.stderr.readline()
        if not line:
            break
        seen.append(line)
        if words in line:
            return seen
    proc.kill()
    raise AssertionError(f"never saw {words!r}: {seen}")


def test_ctrl_c_mid_solve_writes_the_best_plan(tmp_path):
    out = tmp_path / "out"
    proc = _start(["demo", "--n", "300", "--time-limit", "120", "--no-progress",
                   "--out", str(out)])
    _wait_for(proc, "Ctrl-C stops and keeps the best plan")
    time.sleep(1.5)  # well inside the 120 s search
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert time.monotonic() - t0 < 60  # the search stopped, it did not run its 120 s
    assert proc.returncode == 130, stderr
    assert "interrupted; wrote the best plan so far" in stderr
    assert "Traceback" not in stderr
    plan = read_plan(out / "plan.json")  # validates the plan and its reported metrics
    assert plan.mission.n == 300
    doc = json.loads((out / "plan.json").read_text())
    assert doc["solver"]["interrupted"] is True
    assert (out / "plan.csv").exists() and (out / "routes.png").exists()
    assert "makespan" in stdout  # the summary of the plan written
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp folder


def test_ctrl_c_stops_a_campaign_and_keeps_its_scenarios(tmp_path, capsys):
    code, _, err = run(["demo", "--n", "30", "--iterations", "20", "--out", tmp_path / "p",
                        "-q"], capsys)
    assert code == 0, err
    out = tmp_path / "camp"
    proc = _start(["simulate", str(tmp_path / "p" / "plan.json"), "--campaign", "100000",
                   "--budget", "0.01", "--rounds", "1", "--out", str(out)])
    _wait_for(proc, "Ctrl-C stops")
    time.sleep(2.0)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    doc = json.loads((out / "campaign.json").read_text())
    assert doc["interrupted"] is True and 0 < doc["scenarios"] < 100000
    assert doc["lost"] == 0 and doc["doubled"] == 0


@pytest.mark.parametrize("make, words", [
    (lambda d: (d / "out").write_text("x"), "exists and is not a folder"),
    (lambda d: (d / "out" / "plan.json").mkdir(parents=True), "plan.json is a folder"),
    (lambda d: (d / "out" / "routes.png").mkdir(parents=True), "routes.png is a folder"),
    (lambda d: (d / "file").write_text("x"), "is not a folder"),
])
def test_bad_out_fails_before_the_solve_in_one_line(tmp_path, capsys, make, words):
    make(tmp_path)
    out = tmp_path / ("file/sub" if words == "is not a folder" and (tmp_path / "file").exists()
                      else "out")
    t0 = time.monotonic()
    code, stdout, err = run(["plan", _trees(tmp_path), "--base", "0,0,0", "--drones", "2",
                             "--time-limit", "30", "--out", out], capsys)
    assert time.monotonic() - t0 < 20  # not after a 30 s solve
    assert code == 2
    assert words in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    assert "makespan" not in stdout
    # nothing was written beside what was there
    assert not list((tmp_path / "out").glob("plan.csv")) if (tmp_path / "out").is_dir() else True


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write to read-only folders")
def test_unwritable_out_folder(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        code, _, err = run(["plan", _trees(tmp_path), "--base", "0,0,0", "--out",
                            locked / "out"], capsys)
    finally:
        locked.chmod(0o700)
    assert code == 2 and "cannot write" in err and len(err.strip().splitlines()) == 1


def test_unwritable_out_folder_even_as_root(tmp_path, capsys):
    # a path below /proc cannot be created by anyone
    code, _, err = run(["plan", _trees(tmp_path), "--base", "0,0,0", "--out",
                        "/proc/sprayplan-test/out"], capsys)
    assert code == 2 and "cannot write" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_output_set_is_all_or_nothing(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(RuntimeError), output_set(out) as tmp:
        (tmp / "plan.json").write_text("{}")
        raise RuntimeError("a writer failed")
    assert not out.exists() and list(tmp_path.iterdir()) == []
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with output_set(out) as tmp:
        (tmp / "plan.json").write_text("{}")
        (tmp / "plan.json").chmod(0o644)
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt", "plan.json"]
    assert (out / "plan.json").stat().st_mode & 0o777 == 0o644  # modes are kept
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_new_out_folder_and_its_files_get_the_usual_modes(tmp_path, capsys):
    code, _, err = run(["plan", _trees(tmp_path), "--base", "0,0,0", "--iterations", "5",
                        "--out", tmp_path / "new", "-q"], capsys)
    assert code == 0, err
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "new").stat().st_mode & 0o777 == 0o777 & ~mask
    for f in (tmp_path / "new").iterdir():  # files as open() makes them (0644 under 022)
        assert f.stat().st_mode & 0o777 == 0o666 & ~mask, f.name


@pytest.mark.parametrize("extra", [
    [],
    # batteries and tanks: several sorties per drone (a longer search than demo's 5 s default)
    ["--area", "4000", "--preset", "t40", "--reserve", "30", "--dose", "1.5", "--flow-rate", "6"],
])
def test_iterations_give_the_same_plan_twice(tmp_path, capsys, extra):
    for name in ("a", "b"):
        code, _, err = run(["demo", "--n", "60", "--drones", "2", "--iterations", "40",
                            "--seed", "3", *extra, "--out", tmp_path / name, "-q"], capsys)
        assert code == 0, err
    a = json.loads((tmp_path / "a" / "plan.json").read_text())
    b = json.loads((tmp_path / "b" / "plan.json").read_text())
    for doc in (a, b):
        doc["solver"].pop("runtime")
    assert a == b
    assert (tmp_path / "a" / "plan.csv").read_text() == (tmp_path / "b" / "plan.csv").read_text()


def test_json_summary_counts_from_one(tmp_path, capsys):
    code, out, err = run(["plan", _trees(tmp_path), "--base", "0,0,0", "--drones", "2",
                          "--iterations", "5", "--json", "--out", tmp_path / "o"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    assert doc["format"] == "sprayplan.summary/1"
    assert [d["drone"] for d in doc["drones"]] == [1, 2]
    served = sorted(t for d in doc["drones"] for s in d["sorties"] for t in s["targets"])
    assert served == sorted(f"t{i + 1}" for i in range(12))
    plan = read_plan(tmp_path / "o" / "plan.json")
    assert doc["makespan"] == pytest.approx(plan.metrics.makespan)


def test_dry_run_checks_and_writes_nothing(tmp_path, capsys):
    code, out, err = run(["plan", _trees(tmp_path), "--base", "0,0,0", "--drones", "2",
                          "--dry-run", "--out", tmp_path / "o"], capsys)
    assert code == 0, err
    assert "12 targets, 2 drones" in out and not (tmp_path / "o").exists()
    code, _, err = run(["plan", _trees(tmp_path), "--base", "0,0,0", "--endurance", "5",
                        "--dry-run", "--out", tmp_path / "o"], capsys)
    assert code == 3 and "infeasible" in err


def test_quiet_prints_only_errors(tmp_path, capsys):
    p = tmp_path / "dup.csv"
    p.write_text("x,y,z\n1,2,3\n1,2,3\n5,5,5\n")
    code, out, err = run(["plan", p, "--base", "0,0,0", "--iterations", "5", "-q",
                          "--out", tmp_path / "o"], capsys)
    assert code == 0 and out == "" and err == ""


def test_assumed_defaults_and_idle_drones_are_named(tmp_path, capsys):
    p = tmp_path / "two.csv"
    p.write_text("x,y,z\n1,2,3\n5,5,5\n")
    code, _, err = run(["plan", p, "--base", "0,0,0", "--iterations", "5",
                        "--out", tmp_path / "o"], capsys)
    assert code == 0
    assert "assuming 1 drone, a cruise speed of 1 m/s and 0 s of spraying per target" in err
    code, _, err = run(["plan", p, "--base", "0,0,0", "--drones", "5", "--speed", "2",
                          "--spray-time", "1", "--iterations", "5", "--out", tmp_path / "o"],
                         capsys)
    assert code == 0 and "assuming" not in err
    assert "drones 3, 4, 5 have nothing to do (2 targets for 5 drones)" in err
    plan = read_plan(tmp_path / "o" / "plan.json")
    busy = [w for w in plan.metrics.working_time if w > 0]
    assert plan.metrics.spread == pytest.approx(max(busy) - min(busy))


def test_dose_without_flow_rate_warns(tmp_path, capsys):
    code, _, err = run(["plan", _trees(tmp_path), "--base", "0,0,0", "--speed", "2",
                        "--dose", "0.2", "--dry-run", "--out", tmp_path / "o"], capsys)
    assert code == 0
    assert "no flow rate" in err and "0 s of spraying" in err
    code, _, err = run(["plan", _trees(tmp_path), "--base", "0,0,0", "--speed", "2",
                        "--dose", "0.2", "--flow-rate", "6", "--dry-run", "--out",
                        tmp_path / "o"], capsys)
    assert code == 0 and "no flow rate" not in err


def test_a_write_failure_is_one_line_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    import errno

    from sprayplan.io import atomic

    write_bytes = atomic.write_bytes

    def full(path, data):
        if path.name == "plan.csv":
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return write_bytes(path, data)

    monkeypatch.setattr(atomic, "write_bytes", full)
    out = tmp_path / "out"
    code, _, err = run(["plan", _trees(tmp_path), "--base", "0,0,0", "--iterations", "3",
                       "--out", out, "-q"], capsys)
    assert code == 2 and "No space left on device" in err and "plan.csv" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()  # not even plan.json, written before the failure
    assert [p.name for p in tmp_path.iterdir()] == ["trees.csv"]
