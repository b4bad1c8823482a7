"""Every method's knobs from a TOML file (``Params.from_file``, ``sprayplan plan --params``)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from sprayplan import Mission, solve
from sprayplan.cli import main
from sprayplan.errors import InputError
from sprayplan.io import read_plan
from sprayplan.solvers import METHODS, MaxIterations, method_params
from sprayplan.solvers.params import tomllib


def _toml(values: dict[str, object]) -> str:
    def text(v: object) -> str:
        if isinstance(v, tuple):
            return "[" + ", ".join(text(x) for x in v) + "]"
        return json.dumps(v)  # ints, floats, strings and booleans read back as TOML

    return "".join(f"{k} = {text(v)}\n" for k, v in values.items())


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_knob_of_every_method_reads_back(method, tmp_path):
    cls = method_params(method)
    defaults = cls()
    knobs = {f.name: getattr(defaults, f.name) for f in dataclasses.fields(cls)  # type: ignore[arg-type]
             if getattr(defaults, f.name) is not None}  # None: leave the knob out
    path = tmp_path / "p.toml"
    path.write_text(_toml(knobs))
    assert tomllib.loads(path.read_text()).keys() == knobs.keys()
    assert cls.from_file(path) == defaults
    path.write_text("")
    assert cls.from_file(path) == defaults


def test_values_are_typed_as_the_knobs(tmp_path):
    cls = method_params("memetic")
    path = tmp_path / "m.toml"
    path.write_text("population = 30\ndefault_time = 3\nils_ruin = [10, 30]\n"
                    "default_patience = 700\n")
    p = cls.from_file(path)
    assert (p.population, p.default_time, p.ils_ruin, p.default_patience) == (30, 3.0, (10, 30), 700)
    assert isinstance(p.default_time, float) and isinstance(p.ils_ruin, tuple)
    h = method_params("hierarchical")
    path.write_text('outer = "exact"\nbisect_tol = 0.01\n')
    assert (h.from_file(path).outer, h.from_file(path).bisect_tol) == ("exact", 0.01)


@pytest.mark.parametrize(("text", "field", "words"), [
    ("populaton = 3\n", "populaton", "unknown knob"),
    ("population = 2.5\n", "population", "expected an integer"),
    ("population = true\n", "population", "expected an integer"),
    ('default_time = "10"\n', "default_time", "expected a number"),
    ("ils_ruin = [1, 2, 3]\n", "ils_ruin", "an array of 2 values"),
    ("elite = 99\n", None, "elite must be in 0..population"),
    ("population = \n", None, "not TOML"),
])
def test_bad_files_name_the_file_and_the_knob(tmp_path, text, field, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError) as e:
        method_params("memetic").from_file(path)
    assert e.value.file == str(path) and e.value.field == field and words in str(e.value)


def test_greedy_has_no_knobs(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text("population = 30\n")
    with pytest.raises(InputError, match="knobs: none") as e:
        method_params("greedy").from_file(path)
    assert e.value.field == "population"


def test_the_cli_plans_with_the_file_s_knobs(tmp_path, capsys):
    rng = np.random.default_rng(2)
    pts = np.column_stack([rng.uniform(-40, 40, (40, 2)), np.zeros(40)])
    trees = tmp_path / "trees.csv"
    trees.write_text("x,y,z\n" + "".join(f"{x},{y},{z}\n" for x, y, z in pts))
    knobs = tmp_path / "memetic.toml"
    knobs.write_text("population = 8\ngeneration = 5\nneighbours = 4\n")
    out = tmp_path / "out"
    assert main(["plan", str(trees), "--base", "0,0,0", "--drones", "3", "--speed", "2",
                 "--motion", "paper", "--iterations", "6", "--params", str(knobs), "--out",
                 str(out), "-q"]) == 0
    doc = json.loads((out / "plan.json").read_text())
    params = method_params("memetic").from_file(knobs)
    assert doc["solver"]["params"] == json.loads(json.dumps(params.to_dict()))
    mission = Mission.build([0, 0, 0], pts, drones=3, speed=2.0)
    direct = solve(mission, "memetic", seed=0, params=params, stop=MaxIterations(6)).plan
    back = read_plan(out / "plan.json")
    assert [r.sorties for r in back.routes] == [r.sorties for r in direct.routes]
    default = solve(mission, "memetic", seed=0, stop=MaxIterations(6)).plan
    assert [r.sorties for r in default.routes] != [r.sorties for r in direct.routes]
    bad = tmp_path / "bad.toml"
    bad.write_text("populaton = 8\n")
    code = main(["plan", str(trees), "--base", "0,0,0", "--params", str(bad), "--out",
                 str(tmp_path / "o2"), "-q"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "bad.toml" in err and "populaton" in err
    assert not Path(tmp_path / "o2").exists()
