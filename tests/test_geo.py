"""Geodesy, geo readers (CSV, GeoJSON, KML) and their errors, through the API and the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sprayplan import cli
from sprayplan.errors import InputError
from sprayplan.geo import GeoRef, check_latlon, parse_crs
from sprayplan.io import read_mission
from sprayplan.options import MissionOptions

from .geo_data import BASE_L93, base_latlon, l93_csv, latlon_csv, survey

L93_COLUMNS = "id=tree_no,x=x_l93,y=y_l93,ground_alt=ground_z_m,height=height_m"


@given(lat0=st.floats(-85, 85), lon0=st.floats(-180, 180), alt0=st.floats(-400, 5000),
       dlat=st.floats(-0.2, 0.2), dlon=st.floats(-0.2, 0.2), alt=st.floats(-400, 5000))
@settings(max_examples=300, deadline=None)
def test_enu_round_trip_is_exact(lat0: float, lon0: float, alt0: float, dlat: float,
                                 dlon: float, alt: float) -> None:
    geo = GeoRef(lat0, lon0, alt0)
    lat = float(np.clip(lat0 + dlat, -89.9, 89.9))
    lon = (lon0 + dlon + 180.0) % 360.0 - 180.0
    back = geo.to_geodetic(geo.to_enu(lat, lon, alt))
    assert abs(back[0] - lat) <= 1e-9
    assert abs(((back[1] - lon) + 180) % 360 - 180) <= 1e-9
    assert abs(back[2] - alt) <= 1e-6


def test_enu_axes_point_east_north_up() -> None:
    geo = GeoRef(46.0, 6.0, 1000.0)
    np.testing.assert_allclose(geo.to_enu(46.0, 6.0, 1000.0), [0, 0, 0], atol=1e-9)
    e = geo.to_enu(46.0, 6.001, 1000.0)
    n = geo.to_enu(46.001, 6.0, 1000.0)
    u = geo.to_enu(46.0, 6.0, 1010.0)
    assert e[0] == pytest.approx(77.4, abs=0.2) and abs(e[1]) < 0.01
    assert n[1] == pytest.approx(111.1, abs=0.2) and abs(n[0]) < 1e-6
    np.testing.assert_allclose(u, [0, 0, 10], atol=1e-9)


def test_projected_survey_becomes_an_enu_mission(tmp_path: Path) -> None:
    s = survey(25)
    f = tmp_path / "trees_l93.csv"
    f.write_text(l93_csv(s))
    m = read_mission(f, MissionOptions(crs="EPSG:2154", columns=L93_COLUMNS, base=BASE_L93, drones=2, speed=3))
    assert m.geo is not None and m.heights is not None and m.heights.ground is not None
    assert m.geo.crs == "EPSG:2154"
    assert m.ids == tuple(s["id"])
    # the base is the origin; the crowns come back at their lat/lon and ground + height
    back = m.geo.to_geodetic(m.targets)
    np.testing.assert_allclose(back[:, 0], s["lat"], atol=1e-8)
    np.testing.assert_allclose(back[:, 1], s["lon"], atol=1e-8)
    np.testing.assert_allclose(back[:, 2], np.round(s["ground"], 2) + np.round(s["height"], 1),
                               atol=1e-6)
    # Lambert-93 distances agree with the local frame (scale error < 1e-3 here)
    d_l93 = np.hypot(s["x"][1] - s["x"][0], s["y"][1] - s["y"][0])
    d_enu = np.hypot(*(m.targets[1, :2] - m.targets[0, :2]))
    assert d_enu == pytest.approx(d_l93, rel=2e-3)
    # the same base given as lat/lon gives the same frame
    m2 = read_mission(f, MissionOptions(crs="EPSG:2154", columns=L93_COLUMNS, base=base_latlon(), drones=2))
    assert m2.geo is not None
    assert m2.geo.lat == pytest.approx(m.geo.lat, abs=1e-12)
    np.testing.assert_allclose(m2.targets, m.targets, atol=1e-6)


def test_latlon_csv_geojson_and_kml_agree(tmp_path: Path) -> None:
    s = survey(12, seed=3)
    base = base_latlon()
    csv_f = tmp_path / "t.csv"
    csv_f.write_text(latlon_csv(s, alt=False))
    feats = [{"type": "Feature", "id": str(i),
              "geometry": {"type": "Point", "coordinates": [lo, la]},
              "properties": {"ground": g, "h": h}}
             for i, la, lo, g, h in zip(s["id"], s["lat"], s["lon"], s["ground"], s["height"])]
    feats.append({"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [[[0, 0]]]},
                  "properties": {}})
    gj = tmp_path / "t.geojson"
    gj.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    marks = "".join(
        f"<Placemark><name>{i}</name><ExtendedData><Data name='ground_alt'><value>{g}</value></Data>"
        f"<Data name='height'><value>{h}</value></Data></ExtendedData>"
        f"<Point><coordinates>{float(lo)!r},{float(la)!r},0</coordinates></Point></Placemark>"
        for i, la, lo, g, h in zip(s["id"], s["lat"], s["lon"], s["ground"], s["height"]))
    kml = tmp_path / "t.kml"
    kml.write_text('<?xml version="1.0"?><kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
                   f"{marks}<Placemark><name>edge</name><LineString><coordinates>0,0 1,1"
                   "</coordinates></LineString></Placemark></Document></kml>")
    a = read_mission(csv_f, MissionOptions(base=base))
    b = read_mission(gj, MissionOptions(base=base, columns={"ground_alt": "ground", "height": "h"}))
    c = read_mission(kml, MissionOptions(base=base))
    for m in (b, c):
        assert m.ids == a.ids
        np.testing.assert_allclose(m.targets, a.targets, atol=0.01)
    assert a.spray_time.tolist() == [0.0] * 12


def test_crown_altitude_needs_a_base_altitude(tmp_path: Path) -> None:
    s = survey(5)
    f = tmp_path / "t.csv"
    f.write_text(latlon_csv(s, alt=True))
    lat, lon, alt = base_latlon()
    m = read_mission(f, MissionOptions(base=(lat, lon, alt)))
    assert m.heights is not None and m.heights.ground is None
    assert m.spray_time.tolist() == [2.5] * 5
    with pytest.raises(InputError, match="base altitude is needed"):
        read_mission(f, MissionOptions(base=(lat, lon)))


def _cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = cli.main(args)
    return code, capsys.readouterr().err


BAD = [
    ("unknown_crs", "l93", ["--crs", "EPSG:999999"], "unknown CRS 'EPSG:999999'"),
    ("swapped_xy", "l93_swapped", ["--crs", "EPSG:2154"], "x and y look swapped"),
    ("degrees_in_l93", "latlon_as_xy", ["--crs", "EPSG:2154"], "look like degrees"),
    ("lat_out_of_range", "latlon_swapped_far", [], "lat and lon look swapped"),
    ("swapped_in_range", "latlon_swapped_near", [], "lat and lon look swapped, either in the targets"),
    ("base_swapped", "l93", ["--crs", "EPSG:2154", "--base-swap"], "the base looks swapped"),
    ("either_swapped", "latlon", ["--base-swap"], "either in the targets or in --base"),
    ("mixed_columns", "mixed_columns", [], "mixed CRSs: the file has both lat/lon"),
    ("mixed_rows", "mixed_rows", ["--crs", "EPSG:2154"], "mixed CRSs: EPSG:32632 here"),
    ("latlon_with_projected", "latlon", ["--crs", "EPSG:2154"], "mixed CRSs: lat/lon columns"),
    ("kml_with_crs", "kml", ["--crs", "EPSG:2154"], "KML coordinates are always WGS84"),
    ("geojson_crs_clash", "geojson_l93", ["--crs", "EPSG:32632"], "mixed CRSs: --crs says EPSG:32632"),
    ("no_crs", "l93", [], "need their CRS: give --crs"),
    ("no_altitude", "no_alt", [], "no altitude"),
    ("ground_without_height", "ground_only", [], "needs 'height' too"),
    ("unknown_column", "l93", ["--crs", "EPSG:2154", "--columns", "x=easting_m"],
     "column 'easting_m' (mapped to x) is not in the file"),
    ("bad_number", "bad_number", [], "'abc' is not a number"),
]


def _write_bad(kind: str, tmp_path: Path) -> Path:
    s = survey(6)
    text_l93 = l93_csv(s)
    if kind == "l93":
        f, text = "t.csv", text_l93
    elif kind == "l93_swapped":
        f = "t.csv"
        text = "tree_no,y_l93,x_l93,ground_z_m,height_m\n" + "\n".join(text_l93.splitlines()[1:])
    elif kind == "latlon_as_xy":
        f = "t.csv"
        text = "tree_no,x_l93,y_l93,ground_z_m,height_m\n" + "".join(
            f"{i},{lo},{la},1360,5\n" for i, la, lo in zip(s["id"], s["lat"], s["lon"]))
    elif kind == "latlon_swapped_far":  # lon written in the lat column, lat beyond 90 there
        f = "t.csv"
        text = "id,lat,lon,alt\n1,46.2,6.5,1370\n2,120.5,46.2,1370\n"
    elif kind == "latlon_swapped_near":
        f = "t.csv"
        text = "id,lat,lon,alt\n" + "".join(
            f"{i},{lo},{la},1370\n" for i, la, lo in zip(s["id"], s["lat"], s["lon"]))
    elif kind == "latlon":
        f, text = "t.csv", latlon_csv(s)
    elif kind == "mixed_columns":
        f = "t.csv"
        text = "id,lat,lon,x,y,alt\n1,46.2,6.5,974340,6581640,1370\n"
    elif kind == "mixed_rows":
        f = "t.csv"
        text = ("id,x,y,alt,crs\n1,974340,6581640,1370,EPSG:2154\n"
                "2,974350,6581650,1370,EPSG:2154\n3,300000,5100000,1370,EPSG:32632\n")
    elif kind == "kml":
        f = "t.kml"
        text = ('<kml xmlns="http://www.opengis.net/kml/2.2"><Placemark><Point>'
                "<altitudeMode>absolute</altitudeMode><coordinates>6.56,46.28,1370</coordinates>"
                "</Point></Placemark></kml>")
    elif kind == "geojson_l93":
        f = "t.geojson"
        text = json.dumps({"type": "FeatureCollection",
                           "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::2154"}},
                           "features": [{"type": "Feature", "geometry": {
                               "type": "Point", "coordinates": [974340.0, 6581640.0, 1370.0]}}]})
    elif kind == "no_alt":
        f, text = "t.csv", "id,lat,lon,z\n1,46.28,6.56,1370\n"
    elif kind == "ground_only":
        f, text = "t.csv", "id,lat,lon,ground_alt\n1,46.28,6.56,1370\n"
    elif kind == "bad_number":
        f, text = "t.csv", "id,lat,lon,alt\n1,46.28,6.56,1370\n2,46.28,abc,1370\n"
    else:  # pragma: no cover
        raise AssertionError(kind)
    path = tmp_path / f
    path.write_text(text)
    return path


@pytest.mark.parametrize(("name", "kind", "extra", "message"), BAD, ids=[b[0] for b in BAD])
def test_bad_geo_input_is_one_clear_line(name: str, kind: str, extra: list[str], message: str,
                                         tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write_bad(kind, tmp_path)
    lat, lon, alt = base_latlon()
    base = f"{lat},{lon},{alt}"
    if "--base-swap" in extra:
        extra = [e for e in extra if e != "--base-swap"]
        base = f"{lon},{lat},{alt}"
    args = ["plan", str(path), "--base", base, "--out", str(tmp_path / "out"), "--quiet"]
    if kind.startswith("l93") or kind == "latlon_as_xy":
        args += ["--columns", L93_COLUMNS]
    args += extra
    if "--columns" in extra and args.count("--columns") == 2:
        i = args.index("--columns")
        del args[i:i + 2]
    code, err = _cli(args, capsys)
    assert code == 2, err
    lines = [ln for ln in err.strip().splitlines() if "error" in ln]
    assert len(lines) == 1 and "Traceback" not in err
    assert message in lines[0]
    assert str(path) in lines[0]
    assert not (tmp_path / "out").exists()


def test_errors_name_the_row(tmp_path: Path) -> None:
    path = _write_bad("bad_number", tmp_path)
    with pytest.raises(InputError) as e:
        read_mission(path, MissionOptions(base=base_latlon()))
    assert e.value.row == 3 and e.value.field == "lon"
    with pytest.raises(InputError, match="row 3") as e2:
        read_mission(_write_bad("latlon_swapped_far", tmp_path), MissionOptions(base=base_latlon()))
    assert e2.value.field == "lat"


def test_small_checks() -> None:
    with pytest.raises(InputError, match="lat and lon look swapped"):
        check_latlon(np.array([135.0]), np.array([45.0]))
    with pytest.raises(InputError, match="longitude 200"):
        check_latlon(np.array([45.0]), np.array([200.0]))
    assert parse_crs("2154").to_epsg() == 2154
    with pytest.raises(InputError, match="unknown CRS"):
        parse_crs("not a crs")


def test_geojson_and_kml_specifics(tmp_path: Path) -> None:
    lat, lon, alt = base_latlon()
    # GeoJSON written [lat, lon] by mistake: a longitude of 120 lands in the latitude slot
    gj = tmp_path / "t.geojson"
    gj.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": [45.0, 120.0, 10.0]}}]}))
    with pytest.raises(InputError, match=r"GeoJSON positions are \[lon, lat\]"):
        read_mission(gj, MissionOptions(base=(lat, lon, alt)))
    # a third coordinate is the crown top; properties win when they give ground and height
    gj.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "id": 7, "geometry": {"type": "Point", "coordinates": [lon + 1e-4, lat, alt + 9]}},
        {"type": "Feature", "id": 8, "geometry": {"type": "Point", "coordinates": [lon + 2e-4, lat, alt + 12]}},
    ]}))
    m = read_mission(gj, MissionOptions(base=(lat, lon, alt)))
    assert m.ids == ("7", "8") and m.geo is not None
    assert m.geo.to_geodetic(m.targets)[:, 2] == pytest.approx([alt + 9, alt + 12])
    # KML: an absolute altitude counts, clampToGround does not
    pm = ("<Placemark><name>a</name><Point>{mode}<coordinates>{lo},{la},{z}</coordinates>"
          "</Point></Placemark>")
    kml = tmp_path / "t.kml"
    kml.write_text('<kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
                   + pm.format(mode="<altitudeMode>absolute</altitudeMode>", lo=lon + 1e-4, la=lat,
                               z=alt + 7) + "</Document></kml>")
    m = read_mission(kml, MissionOptions(base=(lat, lon, alt)))
    assert m.ids == ("a",)
    assert m.geo is not None and m.geo.to_geodetic(m.targets)[0, 2] == pytest.approx(alt + 7)
    kml.write_text('<kml xmlns="http://www.opengis.net/kml/2.2">'
                   + pm.format(mode="", lo=lon + 1e-4, la=lat, z=alt + 7) + "</kml>")
    with pytest.raises(InputError, match="no altitude"):
        read_mission(kml, MissionOptions(base=(lat, lon, alt)))
    kml.write_text("<kml><Placemark>")
    with pytest.raises(InputError, match="not valid XML"):
        read_mission(kml, MissionOptions(base=(lat, lon, alt)))


@pytest.mark.parametrize(("text", "message"), [
    ("x", "expected NAME=COLUMN"), ("depth=z", "unknown field 'depth'"), ("x=a,x=b", "mapped twice")])
def test_bad_column_mappings(text: str, message: str) -> None:
    from sprayplan.io import parse_columns

    with pytest.raises(InputError, match=message):
        parse_columns(text)


def _refused(path: Path, text: str, match: str | None = None) -> InputError:
    """The error reading the survey ``text`` (written to ``path``) with the test base raises."""
    path.write_text(text)
    with pytest.raises(InputError, match=match) as e:
        read_mission(path, MissionOptions(base=base_latlon()))
    return e.value


def test_ground_above_a_crown_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A survey with crown-top and ground altitudes (as from LiDAR) is read; one whose ground
    lies above a crown stops with exit 2 naming the file, the row, the field and the tree."""
    lat, lon, alt = base_latlon()
    good = tmp_path / "lidar.csv"
    good.write_text("id,lat,lon,alt,ground_alt\n"
                    f"A,{lat + 1e-4},{lon},1372.5,1360.0\nB,{lat + 2e-4},{lon},1371.0,1361.0\n")
    m = read_mission(good, MissionOptions(base=(lat, lon, alt)))
    assert m.heights is not None and m.heights.ground is not None
    back = m.geo.to_geodetic(np.column_stack([m.targets[:, :2], m.heights.ground]))  # type: ignore[union-attr]
    np.testing.assert_allclose(back[:, 2], [1360.0, 1361.0], atol=1e-6)
    bad = tmp_path / "bad.csv"
    bad.write_text("id,lat,lon,alt,ground_alt\n"
                   f"A,{lat + 1e-4},{lon},1372.5,1360.0\nB,{lat + 2e-4},{lon},1358.0,1361.0\n")
    code, err = _cli(["plan", str(bad), "--base", f"{lat},{lon},{alt}", "--quiet", "--out",
                      str(tmp_path / "out")], capsys)
    assert code == 2 and "Traceback" not in err
    line = err.strip().splitlines()[-1]
    assert str(bad) in line and "row 3" in line and "field 'ground_alt'" in line
    assert "tree B" in line and "above the crown top" in line
    assert not (tmp_path / "out").exists()
    # a negative height is the same mistake in the other layout
    e = _refused(tmp_path / "neg.csv", f"id,lat,lon,ground_alt,height\nA,{lat + 1e-4},{lon},1360,-2\n")
    assert (e.row, e.field) == (2, "height")
    _refused(tmp_path / "both.csv", f"id,lat,lon,alt,height\nA,{lat + 1e-4},{lon},1365,5\n",
             match="both a crown-top altitude and a tree height")


def test_crown_sizes_are_read_and_kept(tmp_path: Path) -> None:
    from sprayplan import Plan
    from sprayplan.io import read_plan, write_plan_json

    lat, lon, alt = base_latlon()
    rows = [(lat + 1e-4, lon, 1360.0, 8.0), (lat + 2e-4, lon + 1e-4, 1361.0, 9.0)]
    for col, scale, values in (("crown_radius", 1.0, (1.2, 2.5)), ("crown_diameter", 0.5, (3.0, 4.0))):
        f = tmp_path / f"{col}.csv"
        f.write_text(f"id,lat,lon,ground_alt,height,{col}\n" + "".join(
            f"T{k},{a},{b},{g},{h},{v}\n" for k, ((a, b, g, h), v) in enumerate(zip(rows, values))))
        m = read_mission(f, MissionOptions(base=(lat, lon, alt)))
        assert m.heights is not None and m.heights.crown_radius is not None
        np.testing.assert_allclose(m.heights.crown_radius, np.array(values) * scale)
        # plan.json keeps them
        p = Plan.from_sorties(m, [[[0, 1]]])
        write_plan_json(p, tmp_path / f"{col}.json")
        back = read_plan(tmp_path / f"{col}.json").mission.heights
        assert back is not None and back.crown_radius is not None
        np.testing.assert_allclose(back.crown_radius, m.heights.crown_radius)
    e = _refused(tmp_path / "bad.csv",
                 f"id,lat,lon,ground_alt,height,crown_radius\nA,{lat + 1e-4},{lon},1360,5,-1\n")
    assert (e.row, e.field) == (2, "crown_radius")
    _refused(tmp_path / "two.csv",
             f"id,lat,lon,alt,crown_radius,crown_diameter\nA,{lat + 1e-4},{lon},1365,1,2\n",
             match="give one")
