"""Fleet options through the CLI, fleet files, and plan/mission JSON round trips."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sprayplan import Mission, solve
from sprayplan.cli import main
from sprayplan.fleet import Drone, preset
from sprayplan.io import (
    mission_from_dict,
    mission_to_dict,
    plan_from_dict,
    plan_to_dict,
    read_mission,
    read_plan,
)
from sprayplan.options import MissionOptions
from sprayplan.validate import validate


def run(args, capsys):
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def _trees_csv(path, n=60, dose=True):
    rows = "".join(f"t{i},{i % 10 * 4},{i // 10 * 4 + 3},{i % 3}" + (f",{0.05 + 0.01 * (i % 4)}"
                                                                     if dose else "") + "\n"
                   for i in range(n))
    path.write_text("id,x,y,z" + (",dose" if dose else "") + "\n" + rows)
    return path


def test_demo_with_a_preset_plans_several_sorties(tmp_path, capsys):
    code, out, err = run(["demo", "--n", "300", "--area", "6000", "--preset", "t40",
                          "--drones", "2", "--dose", "0.2", "--flow-rate", "12", "--reserve", "30",
                          "--endurance", "150", "--time-limit", "1", "--out", tmp_path,
                          "--no-progress"], capsys)
    assert code == 0, err
    assert "battery" in out and "litres" in out and "swaps" in out
    plan = read_plan(tmp_path / "plan.json")
    assert all(d.preset == "t40" and d.endurance == 150 and d.reserve == 30 and d.tank == 40
               for d in plan.mission.drones)
    assert np.allclose(plan.mission.spray_time, 0.2 * 60 / 12)
    assert sum(len(r.sorties) for r in plan.routes) > 2
    doc = json.loads((tmp_path / "plan.json").read_text())
    assert doc["mission"]["fleet"][0]["preset"] == "t40"
    assert "swap_time" in doc["drones"][0] and "sortie_litres" in doc["drones"][0]


def test_plan_with_a_mixed_fleet_file_and_a_dose_column(tmp_path, capsys):
    csv = _trees_csv(tmp_path / "trees.csv")
    fleet = tmp_path / "fleet.yaml"
    fleet.write_text("defaults:\n  swap_time: 30\ndrones:\n"
                     "  - {speed: 4, endurance: 60, tank: 1.0, name: small}\n"
                     "  - {preset: t20p, endurance: 90, count: 2}\n")
    code, _out, err = run(["plan", csv, "--base", "0,0,0", "--fleet", fleet, "--spray-time", "1",
                          "--time-limit", "1", "--out", tmp_path / "o", "--no-progress"], capsys)
    assert code == 0, err
    plan = read_plan(tmp_path / "o" / "plan.json")
    assert [d.name for d in plan.mission.drones] == ["small", "DJI Agras T20P", "DJI Agras T20P"]
    assert plan.mission.dose[3] == pytest.approx(0.08)
    assert all(d.swap_time == 30 for d in plan.mission.drones)
    for r in plan.routes:
        for s, litres in zip(r.sorties, plan.metrics.sortie_litres[r.drone]):
            assert litres <= plan.mission.drones[r.drone].tank + 1e-9
            assert litres == pytest.approx(float(plan.mission.dose[list(s)].sum()))


@pytest.mark.parametrize("fleet_text, args, code, match", [
    ('{"drones": []}', [], 2, "no drones"),
    ('{"drones": [{"preset": "t99"}]}', [], 2, "unknown drone preset"),
    ('{"drones": [{"speed": 3, "tank": 0.01}]}', ["--dose", "0.5"], 3, "needs a 0.5 L dose"),
    ('{"drones": [{"speed": 0.1, "endurance": 30}]}', [], 3, "round trip"),
    ('[{"speed": 3}]', ["--drones", "2"], 2, "--drones and --fleet"),
])
def test_bad_fleets_give_one_line_errors(tmp_path, capsys, fleet_text, args, code, match):
    csv = _trees_csv(tmp_path / "trees.csv", n=8, dose=False)
    fleet = tmp_path / "fleet.json"
    fleet.write_text(fleet_text)
    got, _out, err = run(["plan", csv, "--base", "0,0,0", "--fleet", fleet, *args,
                         "--out", tmp_path / "o", "--no-progress"], capsys)
    assert got == code
    assert match in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "plan.json").exists()


def test_infeasible_tree_is_named_by_the_cli(tmp_path, capsys):
    csv = tmp_path / "t.csv"
    csv.write_text("id,x,y,z,dose\nA,1,1,0,1\nbig-one,2,2,0,30\n")
    code, _, err = run(["plan", csv, "--base", "0,0,0", "--preset", "t20p", "--out",
                        tmp_path / "o", "--no-progress"], capsys)
    assert code == 3 and "big-one" in err and "20 L" in err


def test_mission_json_round_trips_the_fleet_and_doses():
    fleet = (preset("t40", reserve=20), Drone(speed=3, endurance=300, tank=10, swap_time=45,
                                              climb_speed=1.5, descent_speed=2.5, name="x",
                                              motion="vehicle", end="land"))
    m = Mission.build([0, 0, 0], [[5, 5, 1], [10, 0, 2]], drones=fleet, dose=[0.3, 0.7])
    back = mission_from_dict(json.loads(json.dumps(mission_to_dict(m))))
    assert back.drones == fleet
    assert np.array_equal(back.dose, m.dose)
    plan = solve(m, "greedy").plan
    d = json.loads(json.dumps(plan_to_dict(plan)))
    p2, reported = plan_from_dict(d)
    validate(p2, reported)
    assert p2.metrics.makespan == pytest.approx(plan.metrics.makespan, rel=1e-12)


def test_old_single_sortie_plan_files_still_read(tmp_path):
    old = {"format": "sprayplan.plan/1",
           "mission": {"name": "", "base": [0, 0, 0], "targets": [[3, 4, 0], [6, 8, 0]],
                       "ids": ["0", "1"], "spray_time": [1.0, 1.0], "drones": 1, "speed": 1.0,
                       "endurance": None},
           "drones": [{"id": 0, "sorties": [[0, 1]], "working_time": 22.0,
                       "sortie_times": [22.0]}],
           "metrics": {"makespan": 22.0, "total": 22.0, "spread": 0.0, "lower_bound": None}}
    path = tmp_path / "old.json"
    path.write_text(json.dumps(old))
    plan = read_plan(path)
    assert plan.metrics.makespan == pytest.approx(22.0)
    assert plan.mission.drones == (Drone(speed=1.0),)
    # a tampered per-sortie time in the file is caught
    old["drones"][0]["sortie_times"] = [21.0]
    path.write_text(json.dumps(old))
    with pytest.raises(Exception, match="sortie 0 time"):
        read_plan(path)


def test_read_mission_with_a_preset_keeps_the_file_doses(tmp_path):
    csv = _trees_csv(tmp_path / "trees.csv", n=12)
    m = read_mission(csv, MissionOptions(base=(0, 0, 0), preset="t40", drones=2, dose=1.0,
                     swap_time=10))
    assert m.m == 2 and all(d.swap_time == 10 and d.tank == 40 for d in m.drones)
    assert m.dose[0] == pytest.approx(0.05)  # the file's column wins over dose=1.0


def test_route_map_draws_each_sortie_in_its_own_shade():
    from sprayplan.plan import Plan
    from sprayplan.plot import route_figure

    d = Drone(speed=1.0, endurance=30.0, swap_time=5.0)
    m = Mission.build([0, 0, 0], [[10, 0, 0], [-10, 0, 0], [0, 12, 0]], drones=[d, d])
    plan = validate(Plan.from_sorties(m, [[[0], [1]], [[2]]]))
    fig = route_figure(plan)
    top = fig.axes[0]
    lines = top.get_lines()
    assert len(lines) == 3
    assert lines[0].get_color() != lines[1].get_color()  # drone 0, sorties 1 and 2
    assert lines[0].get_linestyle() != lines[1].get_linestyle()
    assert {t.get_text() for t in top.texts} == {"S1", "S2"}
    assert "drone 1 (2 sorties)" in [t.get_text() for t in top.get_legend().get_texts()]
    assert "3 sorties" in fig._suptitle.get_text()


def test_options_on_a_mission_file_keep_the_fleet_figures(tmp_path):
    fleet = (preset("t40", reserve=20), Drone(speed=3, endurance=300, tank=10, name="x",
                                              motion="vehicle"))
    m = Mission.build([0, 0, 0], [[5, 5, 1], [10, 0, 2]], drones=fleet, dose=[0.3, 0.7])
    path = tmp_path / "m.json"
    path.write_text(json.dumps(mission_to_dict(m)))
    back = read_mission(path, MissionOptions(endurance=250.0, swap_time=33))
    assert [d.endurance for d in back.drones] == [250.0, 250.0]
    assert [d.tank for d in back.drones] == [40.0, 10.0]
    assert [d.reserve for d in back.drones] == [20.0, 0.0]
    assert all(d.swap_time == 33 for d in back.drones)
    assert np.array_equal(back.dose, m.dose)


def test_huge_fleets_are_refused_before_any_drone_is_built(tmp_path):
    import time

    from sprayplan.cli import main
    from sprayplan.errors import InputError
    from sprayplan.fleet import parse_fleet

    t0 = time.perf_counter()
    with pytest.raises(InputError) as e:
        parse_fleet('{"drones": [{"preset": "t40", "count": 1000000000}]}', "f.json")
    assert e.value.field == "drones[0].count" and time.perf_counter() - t0 < 0.1
    (tmp_path / "t.csv").write_text("x,y,z\n1,2,0\n")
    assert main(["plan", str(tmp_path / "t.csv"), "--base", "0,0,0", "--drones", "1000000000",
                 "--out", str(tmp_path / "o")]) == 2
