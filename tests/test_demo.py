from __future__ import annotations

import numpy as np
import pytest

from sprayplan import demo_field
from sprayplan.options import MissionOptions


def test_demo_is_deterministic_and_shaped_like_the_papers_field():
    a, b = demo_field(seed=3), demo_field(seed=3)
    np.testing.assert_array_equal(a.mission.targets, b.mission.targets)
    assert not np.array_equal(a.mission.targets, demo_field(seed=4).mission.targets)
    m = a.mission
    assert m.n == 163
    x, y = a.outline[:, 0], a.outline[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert area == pytest.approx(800, rel=1e-6)
    # all trees in a half-plane seen from the base (angular span <= pi)
    d = m.targets[:, :2] - m.base[:2]
    assert np.all(d[:, 1] > 0)
    ground_relief = a.ground.max() - a.ground.min()
    assert 2.0 < ground_relief <= 6.0 + 1e-9
    assert np.all(m.targets[:, 2] > a.ground)


@pytest.mark.parametrize("n, area, relief", [(10, 100, 1), (500, 3000, 12)])
def test_demo_parameters(n, area, relief):
    f = demo_field(n=n, area=area, relief=relief, seed=1)
    assert f.mission.n == n
    assert f.ground.max() - f.ground.min() <= relief + 1e-9
    d = f.mission.targets[:, :2] - f.mission.base[:2]
    assert np.all(d[:, 1] > 0)


def test_sample_inputs_read_back_and_match_examples(tmp_path, capsys):
    from pathlib import Path

    from sprayplan.cli import main
    from sprayplan.demo import sample_inputs
    from sprayplan.fleet import parse_fleet
    from sprayplan.io import read_mission
    from sprayplan.sim.events import read_scenario

    assert main(["demo", "--write-inputs", str(tmp_path / "in"), "-q"]) == 0
    d = tmp_path / "in"
    plain = read_mission(d / "trees.csv", MissionOptions(base=(0, 0, 0)))
    euro = read_mission(d / "trees_semicolon.csv", MissionOptions(base=(0, 0, 0)))
    assert plain.n == 40 and plain.ids[0] == "T001" and plain.total_dose > 0
    assert (euro.targets == plain.targets).all() and (euro.dose == plain.dose).all()
    geo = read_mission(d / "trees_geo.csv", MissionOptions(base=(44.1201, 4.8402, 42.37), flow_rate=3.0))
    assert geo.n == 40 and geo.geo is not None and (geo.dose == plain.dose).all()
    assert np.allclose(geo.spray_time, plain.dose / 3.0 * 60.0)  # L / (L/min), in s
    # the geo survey is the same field: the same horizontal layout around the base
    assert np.allclose(geo.targets[:, :2], plain.targets[:, :2], atol=0.01)
    mission = read_mission(d / "mission.json")
    assert (mission.m, mission.drones[0].speed, float(mission.spray_time[0])) == (3, 2.0, 2.0)
    yaml_fleet = parse_fleet((d / "fleet.yaml").read_text(), "fleet.yaml")
    assert yaml_fleet == parse_fleet((d / "fleet.json").read_text(), "fleet.json")
    assert len(yaml_fleet) == 3
    events = read_scenario(d / "events.json", 3)
    assert [(e.kind, e.drone) for e in events] == [("battery", 0), ("fail", 1)]
    examples = Path(__file__).resolve().parents[1] / "examples"
    for name, text in sample_inputs().items():  # the shipped examples are these files
        assert (examples / name).read_text() == text, name
