"""``sprayplan estimate`` and ``sprayplan calibrate``: output, files they accept, one-line errors."""

from __future__ import annotations

import json

import pytest

from sprayplan.cli import main
from sprayplan.motion import read_vehicle_params

from .flight_cases import DATA, flight_json

DENSE = DATA / "dense_v3_hold1_rtl"


def _params(d):
    return [arg for n in (d / "params" / "ORDER").read_text().split()
            for arg in ("--vehicle-params", str(d / "params" / n))]


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_estimate_prints_items_and_the_total(capsys):
    code, out, _ = run(["estimate", DENSE / "mission.waypoints", *_params(DENSE)], capsys)
    assert code == 0
    lines = out.splitlines()
    assert lines[-1].startswith("total (arm to disarm): ")
    total = float(lines[-1].split(":")[1].split()[0])
    assert abs(total / flight_json("dense_v3_hold1_rtl")["flown_s"]["arm_to_disarm"] - 1) < 0.05
    assert sum("NAV_WAYPOINT" in line for line in lines) == 20
    code, out, _ = run(["estimate", DENSE / "mission.waypoints", "--json", *_params(DENSE)], capsys)
    doc = json.loads(out)
    assert doc["total_s"] == pytest.approx(total, abs=0.05) and doc["end"] == "rtl"
    assert len(doc["legs_s"]) == 10


def _as_plan(wpl_path, path):
    rows = [line.split() for line in wpl_path.read_text().splitlines()[1:] if line.strip()]
    home = [float(v) for v in rows[0][8:11]]
    items = [{"type": "SimpleItem", "command": int(r[3]), "frame": int(r[2]), "autoContinue": True,
              "doJumpId": k, "params": [float(v) for v in r[4:11]]} for k, r in enumerate(rows[1:], 1)]
    path.write_text(json.dumps({"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
                                "mission": {"version": 2, "firmwareType": 3, "vehicleType": 2,
                                            "cruiseSpeed": 5, "hoverSpeed": 5, "items": items,
                                            "plannedHomePosition": home}}))
    return path


def test_a_qgc_plan_estimates_as_its_waypoint_file(tmp_path, capsys):
    for name in ("transit_v5_hold2_rtl", "mixed_v5_holdmix_land"):
        d = DATA / name
        plan = _as_plan(d / "mission.waypoints", tmp_path / f"{name}.plan")
        _, a, _ = run(["estimate", d / "mission.waypoints", "--json", *_params(d)], capsys)
        _, b, _ = run(["estimate", plan, "--json", *_params(d)], capsys)
        assert json.loads(a)["total_s"] == pytest.approx(json.loads(b)["total_s"], abs=1e-6)


def test_end_option_adds_or_replaces_the_end(tmp_path, capsys):
    text = (DENSE / "mission.waypoints").read_text().splitlines()
    cut = tmp_path / "noend.waypoints"
    cut.write_text("\n".join(text[:-1]) + "\n")
    code, out, err = run(["estimate", cut], capsys)
    assert code == 0 and "arm to the last item" in out and "no NAV_RETURN_TO_LAUNCH" in err
    _, rtl, _ = run(["estimate", cut, "--end", "rtl", "--json"], capsys)
    _, orig, _ = run(["estimate", DENSE / "mission.waypoints", "--json"], capsys)
    assert json.loads(rtl)["total_s"] == pytest.approx(json.loads(orig)["total_s"])
    _, land, _ = run(["estimate", DENSE / "mission.waypoints", "--end", "land", "--json"], capsys)
    assert json.loads(land)["end"] == "land" and json.loads(land)["total_s"] < json.loads(orig)["total_s"]


def test_rounded_holds_are_warned(capsys):
    code, _, err = run(["estimate", DATA / "mixed_v5_holdmix_land" / "mission.waypoints"], capsys)
    assert code == 0 and err.count("is flown as 2 s") == 2


WPL = "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t46.2791\t6.564\t1359\t1\n"


@pytest.mark.parametrize(("name", "text", "expect"), [
    ("bad.waypoints", "QGC WPL 110\n0 1 0 16 0 0 0 0 46.2 6.5 1359\n", "row 2: expected 12 columns"),
    ("bad.waypoints", WPL + "1\t0\t3\t22\t0\t0\t0\t0\t46.2\tsix\t5\t1\n", "row 3, field 'lon': not a number"),
    ("bad.waypoints", "hello\n", "row 1: not a waypoint file"),
    ("bad.waypoints", WPL + "1\t0\t3\t16\t0\t0\t0\t0\t95\t6.5\t5\t1\n", "row 3, field 'lat'"),
    ("bad.waypoints", WPL + "1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t5\t1\n2\t0\t2\t177\t1\t3\t0\t0\t0\t0\t0\t1\n",
     "row 4, field 'command': DO_JUMP"),
    ("bad.waypoints", WPL + "1\t0\t3\t16\t0\t0\t0\t0\t46.2\t6.5\t5\t1\n", "before NAV_TAKEOFF"),
    ("bad.plan", '{"mission": {"items": [}', "bad.plan, row 1: not valid JSON"),
    ("bad.plan", '{"mission": {"plannedHomePosition": [1, 2], "items": []}}', "plannedHomePosition"),
    ("bad.plan", '{"mission": {"plannedHomePosition": [46, 6, 0], "items": [{"type": "ComplexItem"}]}}',
     "row 1, field 'type': unsupported item type"),
    ("bad.plan", '{"mission": {"plannedHomePosition": [46, 6, 0], "items": [{"type": "SimpleItem", '
     '"command": 16, "frame": 3, "params": [0, 0, 0]}]}}', "row 1, field 'params'"),
])
def test_bad_mission_files_give_one_line_errors(tmp_path, capsys, name, text, expect):
    path = tmp_path / name
    path.write_text(text)
    code, out, err = run(["estimate", path], capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and str(path) in err and expect in err, err


def test_bad_parameter_file_and_missing_files(tmp_path, capsys):
    bad = tmp_path / "v.param"
    bad.write_text("WPNAV_SPEED,500\nWPNAV_ACCEL,fast\n")
    code, _, err = run(["estimate", DENSE / "mission.waypoints", "--vehicle-params", bad], capsys)
    assert code == 2 and err.count("\n") == 1 and "row 2, field 'WPNAV_ACCEL': not a number" in err
    code, _, err = run(["estimate", tmp_path / "none.waypoints"], capsys)
    assert code == 2 and "cannot read mission file" in err
    code, _, err = run(["calibrate", tmp_path / "none.BIN"], capsys)
    assert code == 2 and "no such log file" in err
    junk = tmp_path / "junk.BIN"
    junk.write_bytes(bytes(range(256)) * 40)
    code, _, err = run(["calibrate", junk], capsys)
    assert code == 2 and err.count("\n") == 1 and str(junk) in err
    code, _, err = run(["calibrate", DENSE / "flight_excerpt.BIN", "--fit", "WPNAV_NOPE"], capsys)
    assert code == 2 and "cannot fit 'WPNAV_NOPE'" in err


def test_calibrate_writes_a_file_that_estimate_accepts(tmp_path, capsys):
    out_file = tmp_path / "fitted.param"
    code, out, _ = run(["calibrate", DENSE / "flight_excerpt.BIN", "--out", out_file], capsys)
    assert code == 0 and f"wrote {out_file}" in out
    assert "leg" in out and "arm to disarm" in out and "fitted: SPRAYPLAN_STOP_DELAY" in out
    fitted = read_vehicle_params([out_file])
    assert fitted.WPNAV_SPEED == 10.0 and fitted.SPRAYPLAN_LAND_DELAY > 0
    assert oct(out_file.stat().st_mode & 0o777) in ("0o644", "0o600")
    code, est, _ = run(["estimate", DENSE / "mission.waypoints", "--vehicle-params", out_file, "--json"],
                       capsys)
    flown = flight_json("dense_v3_hold1_rtl")["flown_s"]["arm_to_disarm"]
    assert code == 0 and json.loads(est)["total_s"] == pytest.approx(flown, rel=0.01)


def test_change_speed_items_set_horizontal_climb_and_descent_speeds(tmp_path, capsys):
    head = WPL + "1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10\t1\n"
    wp = "\t0\t3\t16\t1\t0\t0\t0\t46.2791\t6.5645\t30\t1\n"  # 38 m east, 20 m up
    totals = {}
    for label, speeds in {"default": [], "slow": [(1, 2.0)], "climb": [(2, 1.0)],
                          "reset": [(2, 1.0), (2, -2)]}.items():
        lines = [head]
        for k, (kind, v) in enumerate(speeds, start=2):
            lines.append(f"{k}\t0\t2\t178\t{kind}\t{v}\t-1\t0\t0\t0\t0\t1\n")
        lines.append(f"{len(speeds) + 2}" + wp)
        path = tmp_path / f"{label}.waypoints"
        path.write_text("".join(lines))
        code, out, _ = run(["estimate", path, "--json", "--end", "land"], capsys)
        assert code == 0
        totals[label] = json.loads(out)["total_s"]
    assert totals["slow"] > totals["default"] and totals["climb"] > totals["default"]
    assert totals["reset"] == pytest.approx(totals["default"])
