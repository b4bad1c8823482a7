from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sprayplan import InputError, Mission, Plan, PlanValidationError, solve
from sprayplan.io import (
    parse_mission_json,
    parse_targets_csv,
    parse_tsplib,
    plan_to_csv,
    read_mission,
    read_plan,
    write_plan_json,
)
from sprayplan.io.mission_json import mission_to_dict
from sprayplan.options import MissionOptions

DATA = Path(__file__).parent / "data"


def test_csv_with_ids_and_spray_times():
    t = parse_targets_csv("id,x,y,z,spray_time\nA,1,2,3,1.5\nB,4,5,6,\n", "t.csv")
    assert t.ids == ("A", "B")
    np.testing.assert_allclose(t.xyz, [[1, 2, 3], [4, 5, 6]])
    assert t.spray_time[0] == 1.5 and np.isnan(t.spray_time[1])


@pytest.mark.parametrize(
    "text, row, field, words",
    [
        ("x,y\n1,2\n", 1, "z", "missing column 'z'"),
        ("1,2,3\n4,5,6\n", 1, None, "no header"),
        ("x,y,z\n1,2,3\n1,abc,3\n", 3, "y", "'abc' is not a number"),
        ("x,y,z\n1,2,nan\n", 2, "z", "finite"),
        ("x,y,z\n1,2,inf\n", 2, "z", "finite"),
        ("x,y,z\n1,2\n", 2, "z", "missing"),
        ("x,y,z,spray_time\n1,2,3,-1\n", 2, "spray_time", ">= 0"),
        ("x,y,z\n", None, None, "empty"),
        ("id,x,y,z\na,1,2,3\na,2,3,4\n", 3, "id", "already used"),
    ],
)
def test_csv_errors_name_file_row_and_field(text, row, field, words):
    with pytest.raises(InputError) as e:
        parse_targets_csv(text, "trees.csv")
    assert e.value.file == "trees.csv"
    assert e.value.row == row
    assert e.value.field == field
    assert words in str(e.value)
    assert str(e.value).startswith("trees.csv")


def test_tsplib_reads_base_and_targets():
    base, t = parse_tsplib((DATA / "tiny6.tsp").read_text(), "tiny6.tsp")
    np.testing.assert_allclose(base, [0, 0, 0])
    assert t.ids == ("2", "3", "4", "5", "6")
    assert t.xyz.shape == (5, 3) and np.all(t.xyz[:, 2] == 0)


def test_tsplib_att_is_scaled_to_unrounded_pseudo_distance():
    text = "NAME: a\nTYPE: TSP\nDIMENSION: 2\nEDGE_WEIGHT_TYPE: ATT\nNODE_COORD_SECTION\n1 0 0\n2 30 40\nEOF\n"
    base, t = parse_tsplib(text)
    assert np.linalg.norm(t.xyz[0] - base) == pytest.approx(np.sqrt((30**2 + 40**2) / 10))


@pytest.mark.parametrize(
    "text, words",
    [
        ("EDGE_WEIGHT_TYPE: GEO\nNODE_COORD_SECTION\n1 0 0\n2 1 1\nEOF", "not supported"),
        ("EDGE_WEIGHT_TYPE: EUC_2D\nDIMENSION: 3\nNODE_COORD_SECTION\n1 0 0\n2 1 1\nEOF", "DIMENSION"),
        ("EDGE_WEIGHT_TYPE: EUC_2D\nNODE_COORD_SECTION\n1 0 0\n2 x 1\nEOF", "not a number"),
        ("EDGE_WEIGHT_TYPE: EUC_2D\nNODE_COORD_SECTION\n2 0 0\n3 1 1\nEOF", "node 1"),
    ],
)
def test_tsplib_errors(text, words):
    with pytest.raises(InputError, match=words):
        parse_tsplib(text, "x.tsp")


def test_mission_json_round_trip():
    m = Mission.build([1, 2, 3], [[4, 5, 6], [7, 8, 9]], drones=3, speed=2.5,
                      spray_time=[1.0, 2.0], endurance=100.0, ids=["p", "q"], name="t")
    back = parse_mission_json(json.dumps(mission_to_dict(m)))
    np.testing.assert_array_equal(back.targets, m.targets)
    np.testing.assert_array_equal(back.spray_time, m.spray_time)
    assert (back.m, back.drones[0], back.ids, back.name) == (3, m.drones[0], m.ids, "t")


@pytest.mark.parametrize(
    "doc, field",
    [
        ({"targets": [[1, 2, 3]]}, "base"),
        ({"base": [0, 0], "targets": []}, "targets"),
        ({"base": [0, 0], "targets": [[1, "a", 3]]}, "targets[0][1]"),
        ({"base": [0, 0], "targets": [{"x": 1, "y": 2}]}, "targets[0].z"),
        ({"base": [0, 0], "targets": [[1, 2, 3]], "drones": 0}, "drones"),
        ({"base": [0, 0], "targets": [[1, 2, 3]], "speed": -1}, "speed"),
        ({"base": [0, 0], "targets": [[1, 2, 3]], "spray_time": -1}, "spray_time"),
    ],
)
def test_mission_json_errors_name_the_field(doc, field):
    with pytest.raises(InputError) as e:
        parse_mission_json(json.dumps(doc), "m.json")
    assert e.value.field == field and e.value.file == "m.json"


def test_plan_json_round_trip(tmp_path):
    m = Mission.build([0, 0, 0], np.arange(18, dtype=float).reshape(6, 3), drones=2,
                      spray_time=1.0)
    plan = solve(m, "greedy").plan
    path = write_plan_json(plan, tmp_path / "p.json")
    back = read_plan(path)
    assert [r.sorties for r in back.routes] == [r.sorties for r in plan.routes]
    assert back.metrics.makespan == pytest.approx(plan.metrics.makespan)
    assert read_mission(path).n == 6  # a plan file is also a mission file
    # tampered metrics are caught
    doc = json.loads(path.read_text())
    doc["metrics"]["makespan"] = 1.0
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(PlanValidationError, match="reported makespan"):
        read_plan(tmp_path / "bad.json")
    doc["drones"][0]["sorties"] = [[0, 99]]
    (tmp_path / "bad2.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="out of range"):
        read_plan(tmp_path / "bad2.json")
    doc = json.loads(path.read_text())
    doc["format"] = "sprayplan.plan/9"
    (tmp_path / "future.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="plan/9") as err:
        read_plan(tmp_path / "future.json")
    assert err.value.field == "format"


def test_invalid_plan_is_never_written(tmp_path):
    m = Mission.build([0, 0, 0], [[1, 0, 0], [2, 0, 0]], drones=1)
    with pytest.raises(PlanValidationError):
        write_plan_json(Plan.from_tours(m, [[0]]), tmp_path / "p.json")
    assert list(tmp_path.iterdir()) == []


def test_plan_csv_rows():
    m = Mission.build([0, 0, 0], [[3, 4, 0], [6, 8, 0]], drones=1, spray_time=2.0)
    text = plan_to_csv(Plan.from_tours(m, [[0, 1]]))
    rows = [r.split(",") for r in text.strip().splitlines()]
    assert rows[0][:4] == ["drone", "sortie", "order", "target"]
    # counted from 1; the target is named by its id (default: its row, from 1)
    assert rows[1][:4] == ["1", "1", "1", "1"] and rows[2][:4] == ["1", "1", "2", "2"]
    assert float(rows[2][-2]) == pytest.approx(12.0)


def test_read_mission_dispatch_and_overrides(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("x,y,z\n1,1,1\n2,2,2\n")
    with pytest.raises(InputError, match=r"field .base.: a target CSV needs the base position"):
        read_mission(p)
    m = read_mission(p, MissionOptions(base=(0, 0, 0), drones=2, speed=3.0, spray_time=1.0))
    assert (m.m, m.drones[0].speed, float(m.spray_time[0])) == (2, 3.0, 1.0)
    with pytest.raises(InputError, match="unknown file type"):
        read_mission(tmp_path / "t.xlsx")
    with pytest.raises(InputError, match="not found"):
        read_mission(tmp_path / "none.csv", MissionOptions(base=(0, 0)))
