"""Exports checked with real clients: pymavlink's MAVWPLoader, a JSON Schema of QGC's plan
format (jsonschema), MAVSDK's QGC importer and an in-process MissionRawServer; GeoJSON/KML
parsed back; the flown paths take exactly the plan's flight times."""

from __future__ import annotations

import json
import os
import socket
import threading
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from pymavlink import mavwp

from sprayplan import Mission, Plan, cli, solve, validate
from sprayplan.errors import InputError
from sprayplan.export import ExportOptions, plan_missions
from sprayplan.export import items as mi
from sprayplan.formats import write_exports
from sprayplan.io import read_mission, read_plan
from sprayplan.options import MissionOptions

from .geo_data import BASE_L93, l93_csv, survey

L93_COLUMNS = "id=tree_no,x=x_l93,y=y_l93,ground_alt=ground_z_m,height=height_m"


@pytest.fixture(scope="module")
def mission(tmp_path_factory: pytest.TempPathFactory) -> Mission:
    f = tmp_path_factory.mktemp("survey") / "trees_l93.csv"
    f.write_text(l93_csv(survey(24, seed=7, spacing=4.0)))
    return read_mission(f, MissionOptions(crs="EPSG:2154", columns=L93_COLUMNS, base=BASE_L93, drones=3,
                        speed=2.5, spray_time=3.0))


@pytest.fixture(scope="module", name="plan")
def plan_fixture(mission: Mission) -> Plan:
    ids = list(range(mission.n))
    p = Plan.from_sorties(mission, [[ids[0:5], ids[5:9], ids[9:12]], [ids[12:20], ids[20:24]], []])
    return validate(p)


def schema() -> dict[str, object]:
    text = resources.files("sprayplan.export.schemas").joinpath("qgc_plan.schema.json").read_text()
    return json.loads(text)  # type: ignore[no-any-return]


def test_schema_is_a_real_check(tmp_path: Path, plan: Plan) -> None:
    jsonschema.Draft202012Validator.check_schema(schema())
    write_exports(plan, tmp_path, ["qgc"])
    good = json.loads((tmp_path / "drone1_sortie1.plan").read_text())
    jsonschema.validate(good, schema())
    for breakage in (lambda d: d["mission"].pop("plannedHomePosition"),
                     lambda d: d.__setitem__("fileType", "Mission"),
                     lambda d: d["mission"].__setitem__("version", 1),
                     lambda d: d["mission"]["items"][0]["params"].pop(),
                     lambda d: d["mission"]["items"][2]["params"].__setitem__(4, 123.0),
                     lambda d: d["mission"].__setitem__("items", [])):
        bad = json.loads(json.dumps(good))
        breakage(bad)
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, schema())


@pytest.mark.parametrize("options", [
    ExportOptions(),
    ExportOptions(frame="amsl", sprayer="sprayer", end="land", firmware="px4"),
    ExportOptions(frame="terrain", servo=10, pwm_on=2000, pwm_off=1000, set_speed=False),
], ids=["relative-servo-rtl", "amsl-sprayer-land", "terrain"])
def test_every_file_loads_in_real_clients(options: ExportOptions, plan: Plan, tmp_path: Path) -> None:
    written = write_exports(plan, tmp_path, ["qgc", "wpl", "geojson", "kml"], options)
    missions = plan_missions(plan, options)
    assert len(missions) == 5
    assert sorted(p.name for p in written if p.suffix == ".plan") == [
        "drone1_sortie1.plan", "drone1_sortie2.plan", "drone1_sortie3.plan",
        "drone2_sortie1.plan", "drone2_sortie2.plan"]
    sprayed: list[int] = []
    for sm in missions:
        stem = f"drone{sm.drone + 1}_sortie{sm.sortie + 1}"
        # pymavlink reads the waypoint file back: home, then the same items to 1e-7 degrees
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(tmp_path / f"{stem}.waypoints")) == len(sm.items) + 1
        home = loader.wp(0)
        assert (home.command, home.frame) == (mi.NAV_WAYPOINT, mi.FRAME_GLOBAL)
        assert abs(home.x - sm.home[0]) < 1e-7 and abs(home.y - sm.home[1]) < 1e-7
        assert home.z == pytest.approx(sm.home[2], abs=1e-6)
        for k, it in enumerate(sm.items, start=1):
            w = loader.wp(k)
            assert (w.seq, w.command, w.frame) == (k, it.command, it.frame)
            assert [w.param1, w.param2, w.param3, w.param4] == pytest.approx(list(it.params))
            assert abs(w.x - it.lat) < 1e-7 and abs(w.y - it.lon) < 1e-7
            assert w.z == pytest.approx(it.alt, abs=1e-6)
        # the .plan validates against the schema and carries the same items
        doc = json.loads((tmp_path / f"{stem}.plan").read_text())
        jsonschema.validate(doc, schema())
        assert doc["mission"]["firmwareType"] == mi.AUTOPILOTS[options.firmware]
        assert doc["mission"]["plannedHomePosition"] == list(sm.home)
        assert [(i["command"], i["frame"], i["params"]) for i in doc["mission"]["items"]] == [
            (it.command, it.frame, [*it.params, it.lat, it.lon, it.alt]) for it in sm.items]
        sprayed += _check_pattern(plan, sm, options)
    assert sorted(sprayed) == list(range(plan.mission.n))
    _check_geojson_and_kml(plan, tmp_path)


def _check_pattern(plan: Plan, sm: mi.SortieMission, options: ExportOptions) -> list[int]:
    """Takeoff first, return/land last, and per tree: NAV hold 0, on, NAV hold tau, off."""
    m = plan.mission
    assert m.geo is not None and m.heights is not None and m.heights.ground is not None
    items = sm.items
    assert items[0].command == mi.NAV_TAKEOFF
    assert items[-1].command == (mi.NAV_RETURN_TO_LAUNCH if options.end == "rtl" else mi.NAV_LAND)
    assert (items[1].command == mi.DO_CHANGE_SPEED) == options.set_speed
    on_cmd = mi.DO_SET_SERVO if options.sprayer == "servo" else mi.DO_SPRAYER
    ons = [k for k, it in enumerate(items) if it.command == on_cmd and
           it.params[0 if on_cmd == mi.DO_SPRAYER else 1] == (1.0 if on_cmd == mi.DO_SPRAYER
                                                               else options.pwm_on)]
    assert len(ons) == len(sm.targets)
    crowns = m.geo.to_geodetic(m.targets)
    ground = m.geo.to_geodetic(np.column_stack([m.targets[:, :2], m.heights.ground]))[:, 2]
    for k, t in zip(ons, sm.targets):
        before, on, hold, off = items[k - 1], items[k], items[k + 1], items[k + 2]
        assert before.command == hold.command == mi.NAV_WAYPOINT
        assert before.params[0] == 0.0 and hold.params[0] == m.spray_time[t]
        assert (before.lat, before.lon, before.alt) == (hold.lat, hold.lon, hold.alt)
        assert off.command == on_cmd and off.params != on.params
        if on_cmd == mi.DO_SET_SERVO:
            assert on.params[:2] == (options.servo, options.pwm_on)
            assert off.params[:2] == (options.servo, options.pwm_off)
        assert abs(hold.lat - crowns[t, 0]) < 1e-9 and abs(hold.lon - crowns[t, 1]) < 1e-9
        spray_amsl = crowns[t, 2] + m.heights.spray_height
        expected = {"relative": spray_amsl - m.geo.alt, "amsl": spray_amsl,
                    "terrain": spray_amsl - ground[t]}[options.frame]
        assert hold.alt == pytest.approx(expected, abs=1e-4)
    # the flown path takes the plan's flight time for this sortie, plus the climbs the export
    # adds to the legs from and to the base (to well under a mm: corners above a tree take
    # its lat/lon, the local vertical, not the base's ENU up)
    enu = m.geo.to_enu(sm.path[:, 0], sm.path[:, 1], sm.path[:, 2])
    length = float(np.sum(np.linalg.norm(np.diff(enu, axis=0), axis=1)))
    flight, _ = plan.sortie_time(sm.drone, plan.routes[sm.drone].sorties[sm.sortie])
    assert sm.extra_flight >= 0
    assert length / m.drones[sm.drone].speed == pytest.approx(flight + sm.extra_flight, rel=1e-6)
    return list(sm.targets)


def _check_geojson_and_kml(plan: Plan, out: Path) -> None:
    doc = json.loads((out / "plan.geojson").read_text())
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds.count("tree") == plan.mission.n and kinds.count("base") == 1
    routes = [f for f in doc["features"] if f["properties"]["kind"] == "route"]
    # drones and sorties count from 1, as in the file names drone1_sortie1.plan
    files = {p.stem for p in out.glob("drone*_sortie*.plan")}
    assert {f"drone{f['properties']['drone']}_sortie{f['properties']['sortie']}"
            for f in routes} == files == {"drone1_sortie1", "drone1_sortie2", "drone1_sortie3",
                                          "drone2_sortie1", "drone2_sortie2"}
    trees = {f["properties"]["id"]: f["properties"] for f in doc["features"]
             if f["properties"]["kind"] == "tree"}
    for r in plan.routes:
        for s, sortie in enumerate(r.sorties):
            for q, t in enumerate(sortie):
                props = trees[plan.mission.ids[t]]
                assert (props["drone"], props["sortie"], props["order"]) == (r.drone + 1, s + 1,
                                                                              q + 1)
    for f in routes:
        coords = f["geometry"]["coordinates"]
        assert f["geometry"]["type"] == "LineString" and coords[0] == coords[-1]
        assert all(len(c) == 3 and -180 <= c[0] <= 180 and -90 <= c[1] <= 90 for c in coords)
    root = ET.parse(out / "plan.kml").getroot()
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    assert len(root.findall(".//k:LineString", ns)) == 5
    names = {pm.findtext("k:name", namespaces=ns) for pm in root.findall(".//k:Placemark", ns)
             if pm.find("k:LineString", ns) is not None}
    assert names == {n.replace("drone", "drone ").replace("_sortie", " sortie ") for n in files}
    assert len(root.findall(".//k:Point", ns)) == plan.mission.n + 1


def test_mavsdk_imports_and_uploads_every_plan(plan: Plan, tmp_path: Path) -> None:
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw import MissionRaw
    from mavsdk.plugins.mission_raw_server import MissionRawServer, MissionRawServerResult

    written = [p for p in write_exports(plan, tmp_path, ["qgc"]) if p.suffix == ".plan"]
    missions = plan_missions(plan, ExportOptions())
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    vehicle = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    gcs = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        vehicle.add_any_connection(f"udpin://127.0.0.1:{port}")
        server = MissionRawServer(vehicle.server_component())
        received: list[object] = []
        arrived = threading.Event()

        def incoming(result: object, mission_plan: object, _: object) -> None:
            received.append((result, mission_plan))
            arrived.set()

        server.subscribe_incoming_mission(incoming)
        gcs.add_any_connection(f"udpout://127.0.0.1:{port}")
        system = gcs.first_autopilot(15.0)
        assert system is not None, "no MAVLink link on loopback"
        raw = MissionRaw(system)
        for path, sm in zip(written, missions):
            imported = raw.import_qgroundcontrol_mission(str(path)).mission_items
            assert [(i.command, i.frame) for i in imported] == [(it.command, it.frame)
                                                                for it in sm.items]
            arrived.clear()
            raw.upload_mission(imported)
            assert arrived.wait(15.0), "the server never got the mission"
            result, got = received[-1]  # type: ignore[misc]
            assert result == MissionRawServerResult.SUCCESS
            items = got.mission_items
            assert len(items) == len(sm.items)
            for a, it in zip(items, sm.items):
                assert (a.command, a.frame) == (it.command, it.frame)
                assert a.x == round(it.lat * 1e7) and a.y == round(it.lon * 1e7)
                assert a.z == pytest.approx(it.alt, abs=1e-4)
                assert [a.param1, a.param2, a.param3, a.param4] == pytest.approx(list(it.params))
    finally:
        gcs.destroy()
        vehicle.destroy()


def test_cli_plan_export_round_trip(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "trees_l93.csv"
    f.write_text(l93_csv(survey(20, seed=2, spacing=4.0)))
    out = tmp_path / "out"
    base = ",".join(str(v) for v in BASE_L93)
    code = cli.main(["plan", str(f), "--crs", "EPSG:2154", "--columns", L93_COLUMNS, "--base", base,
                     "--drones", "2", "--speed", "3", "--spray-time", "2", "--spray-height", "3",
                     "--export", "qgc,wpl,geojson,kml", "--out", str(out), "--no-progress"])
    text = capsys.readouterr()
    assert code == 0, text.err
    assert "exported 6 files" in text.out
    names = sorted(p.name for p in out.iterdir())
    assert names == ["drone1_sortie1.plan", "drone1_sortie1.waypoints", "drone2_sortie1.plan",
                     "drone2_sortie1.waypoints", "plan.csv", "plan.geojson", "plan.json",
                     "plan.kml", "routes.png"]
    # plan.json is self-contained: geo reference and height model come back, times agree
    plan = read_plan(out / "plan.json")
    m = plan.mission
    assert m.geo is not None and m.geo.crs == "EPSG:2154"
    assert m.heights is not None and m.heights.spray_height == 3.0
    assert m.heights.ground is not None
    doc = json.loads((out / "plan.json").read_text())
    assert doc["mission"]["geo"]["alt"] == BASE_L93[2]
    # replanning from plan.json exports the same missions
    code = cli.main(["plan", str(out / "plan.json"), "--export", "wpl", "--out", str(tmp_path / "o2"),
                     "--quiet"])
    assert code == 0
    assert (tmp_path / "o2" / "drone1_sortie1.waypoints").read_text() == (
        out / "drone1_sortie1.waypoints").read_text()


def test_exports_need_a_geo_mission(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "local.csv"
    f.write_text("x,y,z\n1,2,3\n4,5,6\n")
    code = cli.main(["plan", str(f), "--base", "0,0,0", "--export", "qgc", "--out",
                     str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "geo-referenced mission" in err
    assert not (tmp_path / "out").exists()
    code = cli.main(["plan", str(f), "--base", "0,0,0", "--export", "qgc,dxf", "--quiet",
                     "--out", str(tmp_path / "out")])
    assert code == 2 and "unknown export format 'dxf'" in capsys.readouterr().err
    with pytest.raises(InputError, match="PWM"):
        ExportOptions(pwm_on=5000)
    with pytest.raises(InputError, match="never switch"):
        ExportOptions(pwm_on=1500, pwm_off=1500)


def test_terrain_frame_needs_ground(tmp_path: Path) -> None:
    s = survey(4)
    f = tmp_path / "t.csv"
    f.write_text("id,lat,lon,alt\n" + "".join(
        f"{i},{la},{lo},{g + h}\n" for i, la, lo, g, h in
        zip(s["id"], s["lat"], s["lon"], s["ground"], s["height"])))
    from .geo_data import base_latlon
    m = read_mission(f, MissionOptions(base=base_latlon()))
    p = solve(m, "greedy", seed=0).plan
    with pytest.raises(InputError, match="terrain altitude frame needs the ground"):
        write_exports(p, tmp_path / "o", ["qgc"], ExportOptions(frame="terrain"))
    assert not (tmp_path / "o").exists()
    assert write_exports(p, tmp_path / "o", ["wpl"], ExportOptions(frame="amsl"))


def test_example_script_runs(tmp_path: Path) -> None:
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    data = tmp_path / "survey.csv"
    data.write_text(l93_csv(survey(15, seed=4)))
    env = {"PYTHONPATH": str(root / "src"), "PATH": "/usr/bin:/bin"}
    if "NUMBA_CACHE_DIR" in os.environ:  # this run's compiled kernels (else compiled again)
        env["NUMBA_CACHE_DIR"] = os.environ["NUMBA_CACHE_DIR"]
    run = subprocess.run([sys.executable, str(root / "examples" / "chablais_l93.py"), "--data",
                          str(data), "--out", str(tmp_path / "out")], capture_output=True,
                         text=True, env=env, timeout=300, check=False)
    assert run.returncode == 0, run.stderr
    assert "wrote" in run.stdout and (tmp_path / "out" / "drone1_sortie1.plan").exists()
    missing = subprocess.run([sys.executable, str(root / "examples" / "chablais_l93.py"), "--data",
                              str(tmp_path / "nope.csv")], capture_output=True, text=True, env=env,
                             timeout=300, check=False)
    assert missing.returncode == 0 and "is not here" in missing.stdout


# --- exports that are safe to fly -------------------------------------------------------
ORIGIN = (46.2791, 6.5640, 1000.0)  # base lat, lon, alt AMSL of the small hand-made fields


def _field(tmp_path: Path, trees: list[tuple[float, float, float, float]], *,
           radius: list[float] | None = None, base_alt: float = ORIGIN[2], drones: int = 1,
           name: str = "field.csv", **kw: object) -> Mission:
    """A survey of trees (east, north, ground altitude AMSL, height) in metres around the base."""
    from sprayplan.geo import GeoRef

    geo = GeoRef(*ORIGIN)
    head = "id,lat,lon,ground_alt,height" + (",crown_radius" if radius else "")
    rows = [head]
    for k, (e, n, g, h) in enumerate(trees):
        lat, lon, _ = geo.to_geodetic(np.array([e, n, 0.0]))
        rows.append(f"T{k + 1},{lat:.10f},{lon:.10f},{g},{h}"
                    + (f",{radius[k]}" if radius else ""))
    f = tmp_path / name
    f.write_text("\n".join(rows) + "\n")
    return read_mission(f, MissionOptions(base=(ORIGIN[0], ORIGIN[1], base_alt), drones=drones, speed=3.0,
                        spray_time=2.0, **kw))  # type: ignore[arg-type]


def _one_sortie(m: Mission) -> Plan:
    return validate(Plan.from_sorties(m, [[list(range(m.n))]]))


def _aeqd(lat0: float, lon0: float) -> object:
    """A projection independent of the exporter's ENU frame: azimuthal equidistant at the base."""
    from pyproj import Transformer

    return Transformer.from_crs("EPSG:4326", f"+proj=aeqd +lat_0={lat0} +lon_0={lon0} "
                                "+datum=WGS84 +units=m", always_xy=True)


def _flown_points(path: Path) -> tuple[np.ndarray, list[int]]:
    """The positions the vehicle holds, read back from a waypoint file with pymavlink: (x, y,
    alt AMSL) of home on the ground, each NAV item (take-off above home), home on the ground
    again; and the sequence number of each. Only relative and AMSL frames."""
    loader = mavwp.MAVWPLoader()
    loader.load(str(path))
    home = loader.wp(0)
    proj = _aeqd(home.x, home.y)
    pts, seqs = [(home.x, home.y, home.z)], [0]
    for k in range(1, loader.count()):
        w = loader.wp(k)
        alt = w.z + (home.z if w.frame == mi.FRAME_GLOBAL_RELATIVE_ALT else 0.0)
        if w.command == mi.NAV_TAKEOFF:
            pts.append((home.x, home.y, alt))
        elif w.command == mi.NAV_WAYPOINT:
            pts.append((w.x, w.y, alt))
        else:
            continue
        seqs.append(k)
    pts.append((home.x, home.y, home.z))
    seqs.append(loader.count() - 1)
    a = np.array(pts)
    x, y = proj.transform(a[:, 1], a[:, 0])  # type: ignore[attr-defined]
    return np.column_stack([x, y, a[:, 2]]), seqs


def _brute_clearance(path: Path, m: Mission, radius: np.ndarray,
                     ground: object = None) -> tuple[float, float]:
    """Least distance of the legs in a waypoint file to any crown (a solid cylinder from the
    ground to the crown top) and least height above the ground, by sampling every leg every
    2 cm: a check that shares no code with the exporter's own."""
    assert m.geo is not None and m.heights is not None
    pts, _ = _flown_points(path)
    crowns = m.geo.to_geodetic(m.targets)
    proj = _aeqd(m.geo.lat, m.geo.lon)
    cx, cy = proj.transform(crowns[:, 1], crowns[:, 0])  # type: ignore[attr-defined]
    ground_at_stem = m.geo.to_geodetic(np.column_stack([m.targets[:, :2], m.heights.ground]))[:, 2] \
        if m.heights.ground is not None else np.full(m.n, -np.inf)
    best_crown, best_ground = np.inf, np.inf
    for k in range(len(pts) - 1):
        a, b = pts[k], pts[k + 1]
        t = np.linspace(0, 1, max(2, int(np.linalg.norm(b - a) / 0.02) + 2))
        p = a + t[:, None] * (b - a)
        rho = np.hypot(p[:, None, 0] - cx[None], p[:, None, 1] - cy[None])
        dh = np.maximum(rho - radius[None], 0)
        dz = np.maximum(np.maximum(p[:, None, 2] - crowns[None, :, 2],
                                   ground_at_stem[None] - p[:, None, 2]), 0)
        best_crown = min(best_crown, float(np.min(np.hypot(dh, dz))))
        if ground is not None and 0 < k < len(pts) - 2:
            best_ground = min(best_ground, float(np.min(p[:, 2] - ground(p[:, 0], p[:, 1]))))  # type: ignore[operator]
    return best_crown, best_ground


def test_segment_cylinder_distance_matches_dense_sampling() -> None:
    from sprayplan.export.clearance import segment_cylinder_distance

    rng = np.random.default_rng(3)
    k = 400
    p0 = rng.uniform(-10, 10, (k, 3))
    p1 = rng.uniform(-10, 10, (k, 3))
    centre = rng.uniform(-5, 5, (k, 2))
    radius = rng.uniform(0, 3, k)
    bottom = np.where(rng.random(k) < 0.3, -np.inf, rng.uniform(-8, 0, k))
    top = rng.uniform(0, 8, k)
    got = segment_cylinder_distance(p0, p1, centre, radius, bottom, top)
    t = np.linspace(0, 1, 20001)
    for i in range(k):
        p = p0[i] + t[:, None] * (p1[i] - p0[i])
        rho = np.hypot(p[:, 0] - centre[i, 0], p[:, 1] - centre[i, 1])
        dz = np.maximum(np.maximum(p[:, 2] - top[i], bottom[i] - p[:, 2]), 0)
        want = float(np.min(np.hypot(np.maximum(rho - radius[i], 0), dz)))
        assert got[i] <= want + 1e-9  # never more optimistic than the sampled minimum
        assert got[i] == pytest.approx(want, abs=2e-3)


def test_exported_legs_clear_every_crown_and_the_ground(plan: Plan, tmp_path: Path) -> None:
    """The brute-force check on real files: every leg of every written sortie stays the margin
    away from every crown (default radius) and above the surveyed ground."""
    from sprayplan.export.clearance import ground_model

    options = ExportOptions()
    write_exports(plan, tmp_path, ["wpl"], options)
    m = plan.mission
    ground = ground_model(plan, options)
    assert ground is not None
    proj = _aeqd(m.geo.lat, m.geo.lon)  # type: ignore[union-attr]

    def ground_xy(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        lon, lat = proj.transform(x, y, direction="INVERSE")  # type: ignore[attr-defined]
        return ground.amsl(lat, lon)  # type: ignore[union-attr]

    for f in sorted(tmp_path.glob("*.waypoints")):
        crown, above = _brute_clearance(f, m, np.full(m.n, options.crown_radius), ground_xy)
        assert crown >= options.crown_margin - 1e-3, f.name
        assert above >= options.crown_margin - 1e-3, f.name


@pytest.mark.parametrize("drop", [200.0, 30.0, 0.0, -8.0])
def test_takeoff_climbs_clear_and_every_corner_is_kept(drop: float, tmp_path: Path) -> None:
    """Trees 200 m or 30 m below the base, level with it, or above it: the take-off goes to
    the transit altitude and at least the clearance above the base, the first NAV item after
    it is no lower, every leg is either vertical or level (no diagonal dive), and every
    corner is there: above each tree before the descent and after the climb."""
    g = ORIGIN[2] - drop
    trees = [(30.0, 5.0, g, 12.0), (55.0, -10.0, g + 0.5, 8.0), (70.0, 20.0, g + 1.0, 15.0)]
    m = _field(tmp_path, trees)
    p = _one_sortie(m)
    for frame in ("relative", "amsl"):
        opts = ExportOptions(frame=frame, takeoff_clearance=10.0)
        (sm,) = plan_missions(p, opts)
        take = sm.items[0]
        assert take.command == mi.NAV_TAKEOFF
        home_alt = 0.0 if frame == "relative" else sm.home[2]
        assert take.alt >= home_alt + 10.0 - 1e-9
        first_nav = next(it for it in sm.items[1:] if it.command < 100)  # MAV_CMD_NAV_*
        assert first_nav.command == mi.NAV_WAYPOINT and first_nav.alt >= take.alt - 1e-9
        out = tmp_path / frame
        write_exports(p, out, ["wpl"], opts)
        pts, _ = _flown_points(out / "drone1_sortie1.waypoints")
        seg = np.diff(pts, axis=0)
        flat = np.hypot(seg[:, 0], seg[:, 1])
        assert np.all((flat < 1e-3) | (np.abs(seg[:, 2]) < 1e-6)), seg
        navs = [it for it in sm.items if it.command == mi.NAV_WAYPOINT]
        crowns = m.geo.to_geodetic(m.targets)  # type: ignore[union-attr]
        spray = crowns[:, 2] + 2.5 - (sm.home[2] if frame == "relative" else 0.0)
        for t in range(m.n):
            here = [it.alt for it in navs if abs(it.lat - crowns[t, 0]) < 1e-9
                    and abs(it.lon - crowns[t, 1]) < 1e-9]
            # above it at the transit, the spray point (hold 0, then the hold), the climb
            assert len(here) == 4
            assert here[1] == here[2] == pytest.approx(spray[t], abs=1e-6)
            assert here[0] >= spray[t] + 2.5 - 1e-3 and here[3] >= spray[t] + 2.5 - 1e-3
        crown, _ = _brute_clearance(out / "drone1_sortie1.waypoints", m, np.full(m.n, 2.0))
        assert crown >= 1.0 - 1e-3


def test_trees_far_below_the_base_fly_level_then_descend(tmp_path: Path) -> None:
    m = _field(tmp_path, [(40.0, 0.0, 800.0, 10.0), (60.0, 5.0, 801.0, 9.0)], base_alt=1000.0)
    (sm,) = plan_missions(_one_sortie(m), ExportOptions())
    navs = [it for it in sm.items if it.command in (mi.NAV_TAKEOFF, mi.NAV_WAYPOINT)]
    assert navs[0].alt == pytest.approx(10.0) and navs[1].alt == pytest.approx(10.0)
    # the level flight to above the first tree, at the take-off altitude, then straight down
    assert navs[2].alt == navs[1].alt
    assert navs[3].alt == pytest.approx(810.0 + 2.5 - 1000.0, abs=1e-3)
    assert (navs[2].lat, navs[2].lon) == (navs[3].lat, navs[3].lon)


def test_a_crown_beside_a_spray_column_refuses_the_export(tmp_path: Path) -> None:
    """A tree 12.6 m taller than its neighbour 1.5 m away: the descent to spray the short one
    runs through the tall one's crown. Refused, naming drone, sortie, leg and tree; with a
    narrow crown radius from the survey it passes."""
    from sprayplan.errors import InfeasibleError

    trees = [(20.0, 0.0, 1000.0, 5.0), (21.5, 0.0, 1000.0, 17.6), (40.0, 10.0, 1000.0, 6.0)]
    m = _field(tmp_path, trees)
    p = _one_sortie(m)
    with pytest.raises(InfeasibleError) as e:
        write_exports(p, tmp_path / "out", ["qgc", "wpl", "geojson", "kml"])
    msg = str(e.value)
    assert "drone 1 sortie 1 leg" in msg and "crown of tree T2" in msg and "descent" in msg
    assert not (tmp_path / "out").exists()
    # the planner's own corridor (3 m) saw T2, yet only on the transits: this is new
    assert m.heights is not None and m.heights.corridor == 3.0
    narrow = _field(tmp_path, trees, radius=[0.3, 0.4, 0.3], name="narrow.csv")
    assert narrow.heights is not None and list(narrow.heights.crown_radius) == [0.3, 0.4, 0.3]  # type: ignore[arg-type]
    write_exports(_one_sortie(narrow), tmp_path / "ok", ["wpl"])
    crown, _ = _brute_clearance(tmp_path / "ok" / "drone1_sortie1.waypoints", narrow,
                                np.array([0.3, 0.4, 0.3]))
    assert crown >= 1.0 - 1e-3


def test_a_narrow_planner_corridor_gets_its_transit_raised(tmp_path: Path,
                                                           caplog: pytest.LogCaptureFixture) -> None:
    """With --corridor 0.5 the planner flies a transit 2.5 m beside a tall tree at its crown
    height; the export raises that transit above the crown, says so, and the file is safe."""
    from sprayplan.heights import HeightModel

    trees = [(20.0, 0.0, 1000.0, 5.0), (30.0, 2.5, 1000.0, 14.0), (40.0, 0.0, 1000.0, 5.0)]
    m = _field(tmp_path, trees, heights=HeightModel(corridor=0.5))
    p = validate(Plan.from_sorties(m, [[[0, 2], [1]]]))
    with caplog.at_level("WARNING", logger="sprayplan"):
        missions = plan_missions(p, ExportOptions())
    assert "raised" in caplog.text and "T2" in caplog.text
    assert missions[0].extra_flight > 0
    write_exports(p, tmp_path / "o", ["wpl"])
    crown, _ = _brute_clearance(tmp_path / "o" / "drone1_sortie1.waypoints", m, np.full(3, 2.0))
    assert crown >= 1.0 - 1e-3


def _geotiff(path: Path, fn: object, *, crs: str = "EPSG:2154", cell: float = 0.5,
             half: float = 120.0) -> Path:
    """A GeoTIFF of ground altitudes fn(east, north) around the base (in ``crs``)."""
    import rasterio
    from pyproj import Transformer
    from rasterio.transform import Affine

    to = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    x0, y0 = to.transform(ORIGIN[1], ORIGIN[0])
    n = int(2 * half / cell)
    xs = x0 - half + cell * (np.arange(n) + 0.5)
    ys = y0 + half - cell * (np.arange(n) + 0.5)
    gx, gy = np.meshgrid(xs - x0, ys - y0)
    z = np.asarray(fn(gx, gy), dtype=np.float32)  # type: ignore[operator]
    with rasterio.open(path, "w", driver="GTiff", height=n, width=n, count=1, dtype="float32",
                       crs=crs, transform=Affine(cell, 0.0, x0 - half, 0.0, -cell, y0 + half),
                       nodata=-9999.0) as dst:
        dst.write(z, 1)
    return path


def test_dem_ridge_between_trees_is_caught(tmp_path: Path) -> None:
    """Two trees 40 m apart on flat ground at 1000 m; a DEM ridge between them that rises
    above the transit refuses the export; a lower ridge (1.5 m under the transit) passes."""
    from sprayplan.errors import InfeasibleError
    from sprayplan.export import read_dem

    trees = [(20.0, 0.0, 1000.0, 5.0), (60.0, 0.0, 1000.0, 5.0)]
    m = _field(tmp_path, trees)
    p = _one_sortie(m)
    (sm,) = plan_missions(p, ExportOptions())  # fine on the survey's own (flat) ground
    transit = max(it.alt for it in sm.items if it.command == mi.NAV_WAYPOINT) + ORIGIN[2]

    def ridge(height: float) -> object:
        # the DEM's x/y are Lambert-93 offsets from the base: the ridge runs north-south at
        # the middle of the leg, away from both stems
        return lambda x, y: ORIGIN[2] + height * np.exp(-((x - 40.0) / 3.0) ** 2)

    high = _geotiff(tmp_path / "high.tif", ridge(transit - ORIGIN[2] + 0.5))
    with pytest.raises(InfeasibleError, match=r"leg \d+ .*level.* the ground \(the DEM"):
        plan_missions(p, ExportOptions(dem=read_dem(high)))
    low = _geotiff(tmp_path / "low.tif", ridge(transit - ORIGIN[2] - 1.5))
    dem = read_dem(low)
    missions = plan_missions(p, ExportOptions(dem=dem))
    # terrain frame: each waypoint's altitude is above the DEM under it
    terr = plan_missions(p, ExportOptions(dem=dem, frame="terrain"))
    for a, b in zip(missions[0].items, terr[0].items):
        if a.command == mi.NAV_WAYPOINT:
            g = float(dem.amsl(np.array([a.lat]), np.array([a.lon]))[0])
            assert b.frame == mi.FRAME_GLOBAL_TERRAIN_ALT
            assert b.alt == pytest.approx(a.alt + ORIGIN[2] - g, abs=1e-6)


def test_bad_dem_gets_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trees = [(20.0, 0.0, 1000.0, 5.0), (40.0, 5.0, 1000.0, 6.0)]
    _field(tmp_path, trees)
    csv = tmp_path / "field.csv"
    base = f"{ORIGIN[0]},{ORIGIN[1]},{ORIGIN[2]}"
    common = ["plan", str(csv), "--base", base, "--export", "wpl", "--quiet", "--no-progress"]
    above = _geotiff(tmp_path / "above.tif", lambda x, y: np.full_like(x, 1008.0))
    code = cli.main([*common, "--dem", str(above), "--out", str(tmp_path / "o1")])
    err = capsys.readouterr().err
    assert code == 2 and "above.tif" in err and "tree T1" in err and "crown top" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    small = _geotiff(tmp_path / "small.tif", lambda x, y: np.full_like(x, 999.0), half=10.0)
    code = cli.main([*common, "--dem", str(small), "--out", str(tmp_path / "o2")])
    err = capsys.readouterr().err
    assert code == 2 and "small.tif" in err and "does not cover" in err
    (tmp_path / "junk.tif").write_text("not a raster")
    code = cli.main([*common, "--dem", str(tmp_path / "junk.tif"), "--out", str(tmp_path / "o3")])
    err = capsys.readouterr().err
    assert code == 2 and "junk.tif" in err and "cannot read the DEM" in err
    for k in (1, 2, 3):
        assert not (tmp_path / f"o{k}").exists()
    ok = _geotiff(tmp_path / "ok.tif", lambda x, y: np.full_like(x, 999.8))
    assert cli.main([*common, "--dem", str(ok), "--out", str(tmp_path / "o4")]) == 0
    assert (tmp_path / "o4" / "drone1_sortie1.waypoints").exists()


def test_vertical_speeds_become_do_change_speed_on_ardupilot(tmp_path: Path) -> None:
    from sprayplan.fleet import Drone

    trees = [(20.0, 0.0, 1000.0, 5.0), (40.0, 5.0, 1000.0, 9.0), (30.0, 20.0, 1000.0, 4.0)]
    m = _field(tmp_path, trees)
    m = m.replace(drones=(Drone(speed=4.0, climb_speed=2.5, descent_speed=1.5),))
    p = _one_sortie(m)
    write_exports(p, tmp_path / "o", ["wpl"])
    loader = mavwp.MAVWPLoader()
    loader.load(str(tmp_path / "o" / "drone1_sortie1.waypoints"))
    ws = [loader.wp(k) for k in range(loader.count())]
    speeds = [(k, int(w.param1), w.param2) for k, w in enumerate(ws) if w.command == mi.DO_CHANGE_SPEED]
    assert [s[1:] for s in speeds] == [(1, 4.0), (2, 2.5), (3, 1.5)] or \
        [s[1:] for s in speeds] == [(1, 4.0), (3, 1.5), (2, 2.5)]
    # each vertical one sits right before the first NAV leg that climbs / descends
    navs = [k for k, w in enumerate(ws) if w.command in (mi.NAV_TAKEOFF, mi.NAV_WAYPOINT)][1:]
    first = {}
    for a, b in zip(navs[:-1], navs[1:]):
        dz = ws[b].z - ws[a].z
        kind = 2 if dz > 1e-6 else 3 if dz < -1e-6 else 0
        if kind and kind not in first:
            first[kind] = (a, b)
    assert set(first) == {2, 3}
    for k, kind, _ in speeds[1:]:
        a, b = first[kind]
        assert a < k < b
    # PX4 reads DO_CHANGE_SPEED as the horizontal speed whatever its type: only the cruise one
    (px4,) = plan_missions(p, ExportOptions(firmware="px4"))
    assert [it.params[:2] for it in px4.items if it.command == mi.DO_CHANGE_SPEED] == [(1.0, 4.0)]
    # a drone without vertical speeds gets only the cruise speed
    plain = _one_sortie(m.replace(drones=(Drone(speed=4.0),)))
    (sm2,) = plan_missions(plain, ExportOptions())
    assert [it.params[0] for it in sm2.items if it.command == mi.DO_CHANGE_SPEED] == [1.0]


def test_mission_capacity_per_firmware(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """120 trees in one sortie: about 6 items a tree, over ArduCopter's 718 (with home) and
    PX4's 500; refused with the count, the limit and the sortie size that fits."""
    from sprayplan.errors import InfeasibleError

    rng = np.random.default_rng(5)
    pts: list[tuple[float, float]] = []
    while len(pts) < 120:
        q = rng.uniform(0, 150, 2)
        if all(np.hypot(*(q - np.array(r))) >= 5.0 for r in pts):
            pts.append((float(q[0]), float(q[1])))
    m = _field(tmp_path, [(e + 10.0, n - 75.0, 1000.0, 4.0) for e, n in pts])
    p = _one_sortie(m)
    for firmware, limit in (("ardupilot", 718), ("px4", 500)):
        with pytest.raises(InfeasibleError) as e:
            write_exports(p, tmp_path / "out", ["wpl", "qgc"], ExportOptions(firmware=firmware))
        msg = str(e.value)
        assert f"more than the {limit}" in msg and "drone 1 sortie 1" in msg and "120" in msg
    assert not (tmp_path / "out").exists()
    # a vehicle with more memory (ArduPilot missions on an SD card) takes it
    (sm,) = plan_missions(p, ExportOptions(max_items=2000))
    assert 718 < len(sm.items) + 1 <= 2000
    # the same through the CLI: exit 3, one line; --max-items 2000 writes it
    base = f"{ORIGIN[0]},{ORIGIN[1]},{ORIGIN[2]}"
    args = ["plan", str(tmp_path / "field.csv"), "--base", base, "--export", "wpl", "--quiet",
            "--no-progress", "--method", "greedy"]
    assert cli.main([*args, "--out", str(tmp_path / "c1")]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert "mission items" in err[-1] and "more than the 718" in err[-1]
    assert not (tmp_path / "c1").exists()  # not even plan.json: nothing half-written
    assert cli.main([*args, "--max-items", "2000", "--out", str(tmp_path / "c2")]) == 0
    assert (tmp_path / "c2" / "drone1_sortie1.waypoints").exists()
    with pytest.raises(InputError, match="max items"):
        ExportOptions(max_items=0)


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o002])
def test_output_files_follow_the_umask(umask: int, plan: Plan, tmp_path: Path) -> None:
    import os
    import stat

    from sprayplan.io import write_plan_json

    old = os.umask(umask)
    try:
        written = write_exports(plan, tmp_path, ["qgc", "wpl", "geojson", "kml"])
        written.append(write_plan_json(plan, tmp_path / "plan.json"))
    finally:
        os.umask(old)
    for f in written:
        assert stat.S_IMODE(os.stat(f).st_mode) == 0o666 & ~umask, f.name


def test_clearance_check_agrees_with_brute_force(tmp_path: Path) -> None:
    """Random small fields: the export is refused exactly when dense sampling of the written
    legs finds one closer than the margin to a crown (outside a 1 cm band of sampling
    error); both outcomes occur."""
    from sprayplan.errors import InfeasibleError
    from sprayplan.export.wpl import waypoint_loader, wpl_text

    rng = np.random.default_rng(11)
    outcomes = []
    for case in range(24):
        n = int(rng.integers(2, 6))
        trees = [(float(rng.uniform(5, 20)), float(rng.uniform(-6, 6)), 1000.0,
                  float(rng.uniform(2, 20))) for _ in range(n)]
        radius = [float(r) for r in rng.uniform(0.2, 3.0, n)]
        base_alt = 1000.0 + float(rng.choice([-20.0, 0.0, 15.0]))
        m = _field(tmp_path, trees, radius=radius, base_alt=base_alt, name=f"f{case}.csv")
        p = _one_sortie(m)
        options = ExportOptions()
        refused = False
        try:
            plan_missions(p, options)
        except InfeasibleError:
            refused = True
        sm = mi.sortie_mission(p, 0, 0, options)  # the same items, unchecked
        f = tmp_path / f"f{case}.waypoints"
        f.write_text(wpl_text(waypoint_loader(sm)))
        crown, _ = _brute_clearance(f, m, np.array(radius))
        if abs(crown - options.crown_margin) > 0.01:
            assert refused == (crown < options.crown_margin), (case, crown, refused)
            outcomes.append(refused)
    assert True in outcomes and False in outcomes


def test_cli_export_safety_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _field(tmp_path, [(20.0, 0.0, 1000.0, 5.0), (40.0, 5.0, 1000.0, 6.0)])
    base = f"{ORIGIN[0]},{ORIGIN[1]},{ORIGIN[2]}"
    common = ["plan", str(tmp_path / "field.csv"), "--base", base, "--export", "wpl", "--quiet",
              "--no-progress", "--method", "greedy"]
    assert cli.main([*common, "--takeoff-clearance", "25", "--out", str(tmp_path / "a")]) == 0
    loader = mavwp.MAVWPLoader()
    loader.load(str(tmp_path / "a" / "drone1_sortie1.waypoints"))
    take = loader.wp(1)
    assert take.command == mi.NAV_TAKEOFF and take.z == pytest.approx(25.0)
    navs = [loader.wp(k) for k in range(2, loader.count()) if loader.wp(k).command == mi.NAV_WAYPOINT]
    assert navs[0].z >= take.z and navs[-1].z >= 25.0 - 1e-6  # back above the base as high
    for extra, message in ((["--crown-margin", "3"], "cannot exceed the spray height"),
                           (["--takeoff-clearance", "-1"], "takeoff clearance must be"),
                           (["--crown-radius", "nan"], "")):
        code = cli.main([*common, *extra, "--out", str(tmp_path / "b")])
        err = capsys.readouterr().err
        assert code == 2 and message in err and "Traceback" not in err, err
        assert not (tmp_path / "b").exists()
