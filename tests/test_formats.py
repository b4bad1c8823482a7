"""The one format registry: the CLI's output folder, the web's downloads and the zip of all
of them come from the same entries, byte for byte."""

from __future__ import annotations

import dataclasses
import io
import json
import zipfile

import numpy as np
import pytest

from sprayplan import Mission, formats, solve
from sprayplan.cli import main
from sprayplan.errors import InputError
from sprayplan.formats import FORMATS, Format, Output
from sprayplan.io import plan_to_dict
from sprayplan.web import exports


def _plan():  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(5)
    pts = np.column_stack([rng.uniform(-30, 30, (9, 2)), rng.uniform(0, 5, 9)])
    mission = Mission.build([0, 0, 0], pts, drones=2, speed=2.0, spray_time=1.0,
                            ids=["=1+1", *(f"T{i}" for i in range(2, 10))], name="tiny")
    return solve(mission, "greedy", seed=0).plan


def test_keys_names_and_suffixes_are_unique_and_the_web_lists_the_plan_formats():
    plan_formats = formats.of("plan")
    assert [f.key for f in plan_formats] == ["json", "csv", "png", "qgc", "wpl", "geojson", "kml"]
    assert list(exports.EXPORTS) == [f.key for f in plan_formats]
    for subject in ("plan", "flight", "campaign"):
        group = formats.of(subject)  # type: ignore[arg-type]
        assert len({f.name for f in group}) == len(group)
        assert len({f.suffix for f in group}) == len(group)
    assert formats.output_names("plan") == ["plan.json", "plan.csv", "routes.png"]
    assert formats.output_names("flight") == ["timeline.json", "timeline.png", "routes.png"]
    assert formats.output_names("campaign") == ["campaign.json"]
    assert "timeline" not in exports.EXPORTS


def test_parse_formats():
    assert formats.parse_formats("all") == list(formats.export_keys()) == ["qgc", "wpl",
                                                                           "geojson", "kml"]
    assert formats.parse_formats(" KML,qgc,,kml") == ["kml", "qgc"]
    with pytest.raises(InputError, match="unknown export format 'gpx'"):
        formats.parse_formats("qgc,gpx")
    with pytest.raises(ValueError):
        formats.register(dataclasses.replace(FORMATS["json"], key="zip"))


def test_the_cli_writes_exactly_the_registry_files_and_they_read_back(tmp_path, capsys):
    trees = tmp_path / "trees.csv"
    trees.write_text("x,y,z\n" + "".join(f"{3 * i},{i % 4},0\n" for i in range(8)))
    out = tmp_path / "out"
    assert main(["plan", str(trees), "--base", "0,0,0", "--drones", "2", "--iterations", "2",
                 "--method", "greedy", "--out", str(out), "--json", "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert sorted(p.name for p in out.iterdir()) == sorted(formats.output_names("plan"))
    assert [p.rsplit("/", 1)[-1] for p in summary["files"]] == formats.output_names("plan")
    back = FORMATS["json"].read(out / "plan.json")  # type: ignore[misc]
    doc = json.loads((out / "plan.json").read_text())
    assert plan_to_dict(back, doc["solver"]) == doc
    # the same entry renders the same bytes for the web (apart from the download's own rules)
    web = exports.EXPORTS["json"].render(back, doc["solver"])
    assert web == (out / "plan.json").read_bytes()


def test_downloads_are_the_files_and_the_zip_holds_every_download():
    plan = _plan()
    solver = {"method": "greedy", "seed": 0}
    csv_file = dict(FORMATS["csv"].files(Output(plan)))["plan.csv"].decode()
    download = exports.EXPORTS["csv"].render(plan, solver).decode()
    assert ",=1+1," in csv_file  # the CLI writes the ids as they are
    assert ',"\'=1+1",' in download and ",=1+1," not in download  # spreadsheet-safe
    z = zipfile.ZipFile(io.BytesIO(exports.zip_all(plan, solver, "tiny_plan1")))
    names = z.namelist()
    assert names[:3] == ["tiny_plan1.json", "tiny_plan1.csv", "tiny_plan1_routes.png"]
    assert z.read("tiny_plan1.csv").decode() == download
    assert z.read("tiny_plan1_routes.png")[:8] == b"\x89PNG\r\n\x1a\n"
    skipped = z.read("SKIPPED.txt").decode().splitlines()  # no geo reference: no flight files
    assert [s.split(":")[0] for s in skipped] == [f"tiny_plan1{f.suffix}"
                                                  for f in formats.of("plan", geo=True)]


def test_a_registered_format_is_offered_everywhere(monkeypatch):
    plan = _plan()
    fmt = Format("ids", "Target ids", "ids.txt", "_ids.txt", "text/plain",
                 lambda o: "\n".join(o.plan.mission.ids).encode())
    monkeypatch.setitem(FORMATS, "ids", fmt)
    assert "ids" in exports.EXPORTS and exports.EXPORTS["ids"].format is fmt
    z = zipfile.ZipFile(io.BytesIO(exports.zip_all(plan, {}, "s")))
    assert z.read("s_ids.txt").decode().splitlines()[0] == "=1+1"
    assert formats.render_files(Output(plan), ["ids"]) == [("ids.txt", fmt.render(Output(plan)))]
