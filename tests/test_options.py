"""The options layer: one set of rules for the command line and the web, readers that
take text as well as paths, and errors that name options plainly (each adapter renders
them in its own words)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from sprayplan.cli import _flags, build_parser, main
from sprayplan.errors import InputError, Option, mention
from sprayplan.fleet import preset
from sprayplan.io import TARGET_FORMATS, mission_to_dict, read_mission
from sprayplan.options import MissionOptions, apply, refit

from .geo_data import BASE_L93, l93_csv, survey

SRC = Path(__file__).resolve().parent.parent / "src" / "sprayplan"
L93_COLUMNS = "id=tree_no,x=x_l93,y=y_l93,ground_alt=ground_z_m,height=height_m"
CSV = "id,x,y,z\n" + "\n".join(f"T{i},{3 * i},{i % 4},1" for i in range(8)) + "\n"


def _csv(tmp_path: Path, text: str = CSV) -> Path:
    p = tmp_path / "trees.csv"
    p.write_text(text)
    return p


def test_with_a_preset_speed_and_endurance_override_its_figures(tmp_path: Path) -> None:
    t40 = preset("t40")
    m = read_mission(_csv(tmp_path), MissionOptions(base=(0, 0, 0), preset="t40", drones=2,
                                                    speed=3.0, endurance=500.0, reserve=20.0))
    assert m.m == 2
    for d in m.drones:
        assert (d.speed, d.endurance, d.reserve) == (3.0, 500.0, 20.0)
        assert d.tank == t40.tank and d.swap_time == t40.swap_time  # the rest: the preset's
    plain = read_mission(_csv(tmp_path), MissionOptions(base=(0, 0, 0), drones=3, speed=3.0))
    assert plain.m == 3 and all(d.speed == 3.0 and d.tank is None for d in plain.drones)


def test_a_stored_mission_refits_like_its_file_read_with_the_options(tmp_path: Path) -> None:
    stored = read_mission(_csv(tmp_path), MissionOptions(base=(0, 0, 0), spray_time=2.0))
    path = tmp_path / "m.json"
    path.write_text(json.dumps(mission_to_dict(stored)))
    for o in [MissionOptions(drones=3, speed=2.0, tank=5.0),
              MissionOptions(preset="t20p", drones=2, endurance=400.0),
              MissionOptions(spray_time=4.0, swap_time=30.0, unlimited=frozenset({"tank"}))]:
        assert mission_to_dict(refit(stored, o)) == mission_to_dict(read_mission(path, o)), o


def test_unlimited_clears_a_figure_on_every_drone(tmp_path: Path) -> None:
    m = read_mission(_csv(tmp_path), MissionOptions(base=(0, 0, 0), preset="t40", drones=2))
    assert all(d.tank is not None for d in m.drones)
    cleared = apply(m, MissionOptions(unlimited=frozenset({"tank", "endurance"})))
    assert all(d.tank is None and d.endurance is None for d in cleared.drones)


def test_doses_derive_spray_times_unless_spray_times_are_given(tmp_path: Path) -> None:
    o = MissionOptions(base=(0, 0, 0), dose=0.5, flow_rate=3.0)
    m = read_mission(_csv(tmp_path), o)
    assert np.allclose(m.spray_time, 0.5 / 3.0 * 60) and np.allclose(m.dose, 0.5)
    with pytest.raises(InputError, match="not both") as e:
        read_mission(_csv(tmp_path), o.replace(spray_time=2.0))
    assert e.value.field == "flow_rate" and isinstance(e.value.field, Option)


@pytest.mark.parametrize("name", ["trees.csv", "survey.csv", "m.json", "p.tsp"])
def test_readers_take_text_as_they_take_files(tmp_path: Path, name: str) -> None:
    texts = {"trees.csv": CSV, "survey.csv": l93_csv(survey(12)),
             "m.json": json.dumps({"base": [0, 0, 0], "targets": [[1, 2, 0], [5, 1, 1]],
                                   "drones": 2, "spray_time": [1, 2]}),
             "p.tsp": "NAME: p\nTYPE: TSP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: EUC_2D\n"
                      "NODE_COORD_SECTION\n1 0 0\n2 10 0\n3 0 7\nEOF\n"}
    o = (MissionOptions(crs="EPSG:2154", columns=L93_COLUMNS, base=BASE_L93)
         if name == "survey.csv" else MissionOptions(base=(0, 0, 0)) if name == "trees.csv"
         else MissionOptions(drones=2))
    path = tmp_path / name
    path.write_text(texts[name])
    assert Path(name).suffix in TARGET_FORMATS
    assert mission_to_dict(read_mission(name, o, text=texts[name])) == \
        mission_to_dict(read_mission(path, o))
    with pytest.raises(InputError) as e:  # errors name the source as given
        read_mission("up.csv", MissionOptions(base=(0, 0, 0)), text="x,y,z\n1,oops,2\n")
    assert str(e.value).startswith("up.csv, row 2, field 'y'")


def test_bad_values_name_the_option_plainly() -> None:
    for kwargs, field in [({"drones": 0}, "drones"), ({"speed": 0.0}, "speed"),
                          ({"tank": -1.0}, "tank"), ({"swap_time": -1.0}, "swap_time"),
                          ({"motion": "warp"}, "motion")]:
        with pytest.raises(InputError) as e:
            MissionOptions(**kwargs)  # type: ignore[arg-type]
        assert e.value.field == field and isinstance(e.value.field, Option)
        assert "--" not in str(e.value)


def test_the_cli_renders_options_as_its_flags(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv = _csv(tmp_path)
    code = main(["plan", str(csv), "--base", "0,0,0", "--swap-time", "-3", "--out",
                 str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "field '--swap-time': swap time must be >= 0, got -3" in err, err
    survey_csv = tmp_path / "s.csv"
    survey_csv.write_text(l93_csv(survey(5)))
    code = main(["plan", str(survey_csv), "--crs", "EPSG:2154", "--columns", L93_COLUMNS,
                 "--out", str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "field '--base': a geo survey needs the base position (--base " in err
    e = InputError(f"give {mention('flow_rate')}", field="dose")  # a file's field stays
    assert e.describe(_flags(build_parser()).__getitem__) == "field 'dose': give --flow-rate"


def test_every_option_the_library_names_is_a_flag_of_the_cli() -> None:
    flags = _flags(build_parser())
    named = set()
    for path in SRC.rglob("*.py"):
        text = path.read_text()
        named |= set(re.findall(r"""Option\(["']([a-z_]+)["']\)""", text))
        named |= set(re.findall(r"""mention\(["']([a-z_]+)["']\)""", text))
    assert len(named) > 20
    assert sorted(n for n in named if n not in flags) == []
    assert all(flags[n].startswith("--") for n in named)
