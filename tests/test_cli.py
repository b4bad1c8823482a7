from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sprayplan.cli import main
from sprayplan.io import read_plan
from sprayplan.options import MissionOptions


def run(args, capsys):
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_demo_writes_a_valid_plan(tmp_path, capsys):
    code, out, err = run(["demo", "--out", tmp_path, "--no-progress", "--time-limit", "2"], capsys)
    assert code == 0, err
    assert "makespan" in out and "T_total" in out and "spread" in out
    plan = read_plan(tmp_path / "plan.json")  # validates the reported metrics too
    assert plan.mission.n == 163 and plan.mission.m == 3
    assert (tmp_path / "routes.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = (tmp_path / "plan.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 163
    doc = json.loads((tmp_path / "plan.json").read_text())
    assert doc["format"] == "sprayplan.plan/2"
    assert set(doc["mission"]) >= {"base", "targets", "spray_time", "drones", "speed", "endurance"}
    assert sorted(t for d in doc["drones"] for s in d["sorties"] for t in s) == list(range(163))


def test_plan_from_csv(tmp_path, capsys):
    csv = tmp_path / "trees.csv"
    csv.write_text("id,x,y,z\n" + "".join(f"t{i},{i % 5 * 3},{i // 5 * 3},{i % 3}\n"
                                           for i in range(20)))
    code, _, err = run(["plan", csv, "--base", "0,-2,0", "--drones", "2", "--spray-time", "1",
                          "--out", tmp_path / "o", "--no-progress"], capsys)
    assert code == 0, err
    plan = read_plan(tmp_path / "o" / "plan.json")
    assert plan.mission.ids[0] == "t0" and plan.metrics.spray_time[0] + plan.metrics.spray_time[1] == 20


BAD = [  # (file text, extra arguments, exit code: 2 bad input, 3 infeasible, error words)
    ("x,y\n1,2\n", [], 2, "trees.csv, row 1, field 'z': missing column"),
    ("x,y,z\n1,2,3\n4,oops,6\n", [], 2, "trees.csv, row 3, field 'y'"),
    ("x,y,z\n1,2,3\n4,nan,6\n", [], 2, "row 3, field 'y': value must be finite"),
    ("x,y,z\n1,2,3\n4,5,inf\n", [], 2, "row 3, field 'z': value must be finite"),
    ("x,y,z\n1,2,3\n", ["--drones", "0"], 2, "--drones"),
    ("x,y,z\n1,2,3\n", ["--speed", "0"], 2, "speed must be > 0"),
    ("x,y,z\n1,2,3\n", ["--speed", "-1"], 2, "speed must be > 0"),
    ("x,y,z\n1,2,3\n", ["--spray-time", "-2"], 2, "spray time must be >= 0"),
    ("x,y,z\n1,2,3\n", ["--spray-time", "nan"], 2,
     "field '--spray-time': spray time must be a finite number, got nan"),
    ("x,y,z\n1,2,3\n", ["--endurance", "inf"], 2, "field '--endurance': endurance must be a finite"),
    ("x,y,z,spray_time\n1,2,3,-2\n", [], 2, "row 2, field 'spray_time'"),
    ("x,y,z\n", [], 2, "trees.csv: the target list is empty"),
    ("x,y,z\n1,5,2,3\n", [], 2,
     "row 2: 4 values for the 3 columns of the header (decimal commas"),
    ("x,y,z\n1,2,3\n400,0,0\n", ["--endurance", "100"], 3, "target 2 at (400.00, 0.00, 0.00)"),
]


@pytest.mark.parametrize("text, extra, exit_code, words", BAD)
def test_bad_input_one_line_error_no_output(tmp_path, capsys, text, extra, exit_code, words):
    csv = tmp_path / "trees.csv"
    csv.write_text(text)
    out_dir = tmp_path / "out"
    code, _, err = run(["plan", csv, "--base", "0,0,0", "--drones", "2", *extra,
                          "--out", out_dir, "--no-progress"], capsys)
    assert code == exit_code, err
    assert words in err, err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out_dir.exists() or list(out_dir.iterdir()) == []


@pytest.mark.parametrize("extra, words", [
    (["--seed", "-3"], "argument --seed: a seed must be an integer >= 0, got -3"),
    (["--time-limit", "nan"], "field '--time-limit': time limit must be a number of seconds"),
    (["--time-limit", "inf"], "field '--time-limit': time limit must be a number of seconds"),
])
def test_bad_solver_arguments_stop_before_planning(tmp_path, capsys, extra, words):
    csv = tmp_path / "trees.csv"
    csv.write_text("x,y,z\n1,2,3\n4,5,6\n")
    try:
        code, _, err = run(["plan", csv, "--base", "0,0,0", *extra, "--out", tmp_path / "o",
                            "--no-progress"], capsys)
    except SystemExit as stop:  # argparse's own type errors
        code, err = stop.code, capsys.readouterr().err
    assert code == 2 and words in err, err
    assert "Traceback" not in err and not (tmp_path / "o").exists()


def test_infeasible_is_reported_as_such(tmp_path, capsys):
    csv = tmp_path / "trees.csv"
    csv.write_text("x,y,z\n1,2,3\n400,0,0\n")
    code, _, err = run(["plan", csv, "--base", "0,0,0", "--drones", "1", "--endurance", "100",
                        "--out", tmp_path / "o"], capsys)
    assert code == 3 and "infeasible" in err


def test_duplicates_warn_but_plan(tmp_path, capsys):
    csv = tmp_path / "trees.csv"
    csv.write_text("x,y,z\n1,2,3\n1,2,3\n5,5,5\n")
    code, _, err = run(["plan", csv, "--base", "0,0,0", "--drones", "2", "--out", tmp_path / "o",
                        "--no-progress", "--iterations", "5"], capsys)
    assert code == 0
    assert "share a position (ids 1, 2)" in err  # ids, from 1: not the indices


def test_real_entry_point_has_no_traceback(tmp_path):
    csv = tmp_path / "trees.csv"
    csv.write_text("x,y,z\n1,2,abc\n")
    proc = subprocess.run([sys.executable, "-m", "sprayplan.cli", "plan", str(csv), "--base",
                           "0,0", "--drones", "1", "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"sprayplan: error: {csv}, row 2, field 'z': "
                                   "'abc' is not a number")


def test_missing_file(tmp_path, capsys):
    code, _, err = run(["plan", tmp_path / "nope.csv", "--base", "0,0", "--drones", "1"], capsys)
    assert code == 2 and "file not found" in err


def test_readme_test_command_is_what_ci_runs():
    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    ci = (root / ".ci" / "run").read_text()
    cmd = "python -m pip install -e '.[dev]' && python -m pytest -q"
    assert cmd in readme
    for part in cmd.split(" && "):
        assert part in ci
    assert "sprayplan demo" in readme


def _actions(parser):
    import argparse

    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                yield from ((name, b) for b in sub._actions)


def test_help_states_every_default():
    from sprayplan.cli import build_parser

    for command, a in _actions(build_parser()):
        if command not in ("plan", "demo", "simulate", "serve", "experiment", "presets"):
            continue  # batch and fleet-size: see tests/test_batch.py
        if a.default in (None, False, [], "==SUPPRESS==") or a.help is None or not a.option_strings:
            continue
        assert "default" in a.help, f"{command} {a.option_strings[0]}: {a.help}"


def test_demo_help_has_its_own_description(capsys):
    with pytest.raises(SystemExit):
        main(["demo", "--help"])
    text = capsys.readouterr().out
    assert "demo field" in text and "--write-inputs" in text
    with pytest.raises(SystemExit):
        main(["plan", "--help"])
    text = capsys.readouterr().out
    for opt in ("--iterations", "--json", "--dry-run", "--quiet", "--columns", "--fleet"):
        assert opt in text


def test_semicolon_csv_with_decimal_commas_plans_like_the_comma_one(tmp_path, capsys):
    comma = tmp_path / "a.csv"
    comma.write_text("id,x,y,z\nA,1.5,2,0\nB,3,4.25,1\n")
    semi = tmp_path / "b.csv"
    semi.write_text("id;x;y;z\nA;1,5;2;0\nB;3;4,25;1\n")
    tsv = tmp_path / "c.tsv"
    tsv.write_text("id\tx\ty\tz\nA\t1.5\t2\t0\nB\t3\t4.25\t1\n")
    from sprayplan.io import read_mission

    ms = [read_mission(p, MissionOptions(base=(0, 0, 0))) for p in (comma, semi, tsv)]
    for m in ms[1:]:
        assert m.ids == ms[0].ids
        assert (m.targets == ms[0].targets).all()
