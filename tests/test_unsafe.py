"""Trees whose spray column passes too close to a taller crown: refused by default, left out
before planning with ``--unsafe-trees skip`` (and kept as obstacles for the exports)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sprayplan import Mission, Plan, cli, validate
from sprayplan.errors import InfeasibleError, InputError
from sprayplan.export import ExportOptions, plan_missions
from sprayplan.export.unsafe import skip_unsafe, unsafe_columns
from sprayplan.formats import write_exports
from sprayplan.io import mission_from_dict, mission_to_dict, plan_from_dict, read_plan
from sprayplan.io.plan_json import plan_to_dict
from sprayplan.options import MissionOptions

from .test_export import ORIGIN, _brute_clearance, _field, _geotiff

BASE = f"{ORIGIN[0]},{ORIGIN[1]},{ORIGIN[2]}"
# T1 is 5 m tall, 1.5 m beside the 17.6 m T2: spraying T1 from above descends through T2's
# crown (2 m radius); T3 stands alone
TREES = [(20.0, 0.0, 1000.0, 5.0), (21.5, 0.0, 1000.0, 17.6), (40.0, 10.0, 1000.0, 6.0)]


def _plan_cli(tmp_path: Path, *extra: str) -> list[str]:
    _field(tmp_path, TREES)
    return ["plan", str(tmp_path / "field.csv"), "--base", BASE, "--export", "all",
            "--no-progress", "--method", "greedy", "--spray-time", "2", *extra]


def test_refuse_names_the_tree_and_the_option(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main([*_plan_cli(tmp_path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 3, err
    line = err.strip().splitlines()[-1]
    assert "crown of tree T2" in line and "1 tree(s) (T1)" in line
    assert "--unsafe-trees skip" in line and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_skip_plans_the_rest_and_exports_safely(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    code = cli.main([*_plan_cli(tmp_path, "--unsafe-trees", "skip"), "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    warning = [ln for ln in captured.err.splitlines() if "left out as unsafe" in ln]
    assert len(warning) == 1 and "1 of 3 trees" in warning[0] and "T1 (beside T2)" in warning[0]
    assert "2 of 3 trees planned; 1 skipped as unsafe: T1" in captured.out
    doc = json.loads((out / "plan.json").read_text())
    (skipped,) = doc["mission"]["skipped"]
    assert skipped["id"] == "T1" and "crown of tree T2" in skipped["reason"]
    assert doc["mission"]["ids"] == ["T2", "T3"]
    plan = read_plan(out / "plan.json")  # the validator recomputes every figure
    assert [t.id for t in plan.mission.skipped] == ["T1"]
    # every written leg clears every crown, the skipped tree's too (dense sampling)
    full = _field(tmp_path, TREES, name="full.csv")
    for f in sorted(out.glob("*.waypoints")):
        crown, _ = _brute_clearance(f, full, np.full(3, 2.0))
        assert crown >= 1.0 - 1e-3, f.name
    assert (out / "drone1_sortie1.plan").exists() and (out / "plan.kml").exists()
    # the same plan file exports again (the clearance check passes on the loaded plan)
    write_exports(plan, tmp_path / "again", ["wpl"])


def test_skip_with_a_dem_and_the_terrain_frame(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    dem = _geotiff(tmp_path / "flat.tif", lambda x, y: np.full_like(x, 999.8))
    args = _plan_cli(tmp_path, "--dem", str(dem), "--frame", "terrain", "--quiet")
    assert cli.main([*args, "--out", str(tmp_path / "a")]) == 3
    assert "--unsafe-trees skip" in capsys.readouterr().err
    capsys.readouterr()
    assert cli.main([*args, "--unsafe-trees", "skip", "--json", "--out", str(tmp_path / "b")]) == 0
    doc = json.loads((tmp_path / "b" / "plan.json").read_text())
    assert [t["id"] for t in doc["mission"]["skipped"]] == ["T1"]
    summary = json.loads(capsys.readouterr().out)
    assert summary["targets"] == 2 and [t["id"] for t in summary["skipped"]] == ["T1"]
    assert "crown of tree T2" in summary["skipped"][0]["reason"]


def test_skipped_trees_stay_obstacles(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """B (8 m) is skipped beside the 20 m C; the transit D -> E passes 0.5 m beside B's
    crown and 5 m from C (outside the planner's 3 m corridor), at 7 m: the export raises
    it over B, and the written file clears B. Without B as an obstacle it would not."""
    trees = [(20.0, 0.0, 1000.0, 8.0), (20.0, -2.5, 1000.0, 20.0),
             (5.0, 2.5, 1000.0, 2.0), (40.0, 2.5, 1000.0, 2.0)]
    m = _field(tmp_path, trees, unsafe_trees="skip")
    assert m.ids == ("T2", "T3", "T4") and [t.id for t in m.skipped] == ["T1"]
    p = validate(Plan.from_sorties(m, [[[1, 2, 0]]]))  # D, E, then C
    with caplog.at_level("WARNING", logger="sprayplan"):
        write_exports(p, tmp_path / "o", ["wpl"])
    assert "raised" in caplog.text and "crown of tree T1" in caplog.text
    full = _field(tmp_path, trees, name="full.csv")
    crown, _ = _brute_clearance(tmp_path / "o" / "drone1_sortie1.waypoints", full, np.full(4, 2.0))
    assert crown >= 1.0 - 1e-3
    blind = validate(Plan.from_sorties(m.replace(skipped=()), [[[1, 2, 0]]]))
    write_exports(blind, tmp_path / "blind", ["wpl"])
    crown, _ = _brute_clearance(tmp_path / "blind" / "drone1_sortie1.waypoints", full,
                                np.full(4, 2.0))
    assert crown < 1.0


def test_plan_json_round_trip_with_skipped_trees(tmp_path: Path) -> None:
    m = _field(tmp_path, TREES, radius=[2.0, 2.0, 1.5], unsafe_trees="skip")
    p = validate(Plan.from_sorties(m, [[[0, 1]]]))
    back, reported = plan_from_dict(json.loads(json.dumps(plan_to_dict(p))))
    validate(back, reported)
    assert back.mission.skipped == m.skipped and back.mission.ids == m.ids
    (t,) = back.mission.skipped
    assert t.crown_radius == 2.0 and t.ground is not None
    assert t.crown == pytest.approx(tuple(_field(tmp_path, TREES, name="f.csv").targets[0]))
    d = mission_to_dict(m)
    for bad, field in (("x", "skipped"), ([{"reason": "", "crown": [0, 0, 1]}], "skipped[0]"),
                       ([{"id": "A", "reason": "", "crown": [0, 0]}], "skipped[0].crown"),
                       ([{"id": "A", "reason": "", "crown": [0, 0, 1], "ground": 5}],
                        "skipped[0]")):
        with pytest.raises(InputError) as e:
            mission_from_dict({**d, "skipped": bad}, "m.json")
        assert e.value.field == field and e.value.file == "m.json"


def test_skip_needs_a_geo_survey(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "plain.csv"
    f.write_text("x,y,z\n1,2,3\n4,5,6\n")
    code = cli.main(["plan", str(f), "--base", "0,0,0", "--unsafe-trees", "skip", "--quiet",
                     "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "--unsafe-trees" in err and "geo survey" in err
    with pytest.raises(InputError, match="refuse or skip"):
        MissionOptions(unsafe_trees="drop")


def _brute_unsafe(m: Mission, radius: np.ndarray, margin: float, band: float
                  ) -> tuple[set[int], set[int]]:
    """(surely unsafe, surely safe) targets by a direct check of every pair, in ENU: the
    column above i (from its spray point up) against the solid cylinder of every other tree
    (from the ground to its crown top; the column reaches above it, so its foot is what
    counts); a ``band`` either side of the margin is left out."""
    assert m.heights is not None
    xy, top = m.targets[:, :2], m.targets[:, 2]
    z = top + m.heights.spray_height
    unsafe, safe = set(), set()
    for i in range(m.n):
        best = np.inf
        for j in range(m.n):
            if i == j:
                continue
            dh = max(float(np.hypot(*(xy[i] - xy[j]))) - radius[j], 0.0)
            dz = max(z[i] - top[j], 0.0)
            best = min(best, float(np.hypot(dh, dz)))
        if best < margin - band:
            unsafe.add(i)
        elif best > margin + band:
            safe.add(i)
    return unsafe, safe


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(st.tuples(st.floats(5, 15), st.floats(-5, 5), st.floats(995, 1005),
                          st.floats(1, 20), st.floats(0.2, 3)), min_size=2, max_size=7),
       st.sampled_from([0.5, 1.0, 2.0]))
def test_skipped_set_is_the_brute_force_set(tmp_path: Path, trees: list[tuple[float, ...]],
                                            margin: float) -> None:
    """Random small fields on uneven ground: the trees left out are exactly those whose
    column a direct check of every pair finds closer than the margin to another crown;
    the whole field's export is refused exactly when there are some, and what is left
    exports in one sortie and passes the clearance check."""
    radius = [t[4] for t in trees]
    field = [(t[0], t[1], t[2], t[3]) for t in trees]
    m = _field(tmp_path, field, radius=radius)
    options = ExportOptions(crown_margin=margin)
    found = {u.target for u in unsafe_columns(m, options)}
    unsafe, safe = _brute_unsafe(m, np.array(radius), margin, 1e-4)
    assert unsafe <= found and not (found & safe), (found, unsafe, safe)
    # and the exports' own check refuses the whole field exactly when some column is unsafe
    try:
        plan_missions(validate(Plan.from_sorties(m, [[list(range(m.n))]])), options)
        refused = False
    except InfeasibleError:
        refused = True
    assert refused == bool(found)
    assert len(found) < m.n  # the tallest tree's column clears every crown
    left = skip_unsafe(m, options)
    assert [t.id for t in left.skipped] == [m.ids[i] for i in sorted(found)]
    assert left.ids == tuple(m.ids[i] for i in range(m.n) if i not in found)
    plan_missions(validate(Plan.from_sorties(left, [[list(range(left.n))]])), options)


def test_web_upload_skips_unsafe_trees(tmp_path: Path) -> None:
    pytest.importorskip("fastapi")
    from sprayplan.web import create_app

    from .test_web_api import api_client
    from .web_cases import upload

    _field(tmp_path, TREES)
    text = (tmp_path / "field.csv").read_text()
    with api_client(create_app(tmp_path / "w.db", workers=1)) as client:
        r = upload(client, text, base=BASE, unsafe_trees="skip")
        assert r.status_code == 201, r.text
        mission = r.json()["mission"]
        assert mission["ids"] == ["T2", "T3"] and mission["skipped"][0]["id"] == "T1"
        r = upload(client, text, base=BASE, unsafe_trees="drop")
        assert r.status_code == 422
