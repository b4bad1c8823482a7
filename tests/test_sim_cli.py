"""``sprayplan simulate``: files written, the event log, campaigns, and clear errors."""

from __future__ import annotations

import json

import pytest

from sprayplan.cli import main
from sprayplan.io import write_plan_json

from .sim_cases import field, limited_field, plan_for


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("sim") / "plan.json"
    write_plan_json(plan_for(limited_field()), path)
    return path


def run(args, capsys):
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_simulate_writes_timeline_and_figures(plan_file, tmp_path, capsys):
    out = tmp_path / "o"
    code, text, err = run(["simulate", plan_file, "--fail", "2@20", "--battery-factor",
                           "1=1.5@10", "--rounds", "5", "--out", out], capsys)
    assert code == 0, err
    assert "drone 2 fails" in text and "drone 1 battery now drains" in text and "battery now drains x1.5" in text
    assert "coverage: 40/40 sprayed" in text and "0 lost, 0 sprayed twice" in text
    doc = json.loads((out / "timeline.json").read_text())
    assert doc["format"] == "sprayplan.timeline/1"
    assert sorted(s["target"] for s in doc["sprays"]) == list(range(40))
    assert all(set(s) >= {"target", "drone", "t"} for s in doc["sprays"])
    assert doc["unserved"] == [] and doc["check"]["lost"] == []
    assert [e["type"] for e in doc["events"] if e["type"] != "replan"][:2] == ["battery", "fail"]
    assert len(doc["replans"]) == 2 and all({"t", "latency", "makespan"} <= set(r)
                                            for r in doc["replans"])
    for name in ("timeline.png", "routes.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_scenario_file_and_all_failing(plan_file, tmp_path, capsys):
    sc = tmp_path / "s.json"
    sc.write_text(json.dumps({"format": "sprayplan.scenario/1", "events": [
        {"t": 5, "type": "fail", "drone": 1}, {"t": 6, "type": "fail", "drone": 2},
        {"t": 7, "type": "fail", "drone": 3}]}))
    code, text, err = run(["simulate", plan_file, "--scenario", sc, "--rounds", "3",
                           "--out", tmp_path / "o"], capsys)
    assert code == 0, err
    doc = json.loads((tmp_path / "o" / "timeline.json").read_text())
    assert doc["unserved"] and len(doc["unserved"]) + len(doc["sprays"]) == 40
    assert "unserved" in text and "no drone left can reach them" in text


def test_campaign_writes_its_figures(plan_file, tmp_path, capsys):
    code, text, err = run(["simulate", plan_file, "--campaign", "6", "--seed", "2",
                           "--out", tmp_path], capsys)
    assert code == 0, err
    doc = json.loads((tmp_path / "campaign.json").read_text())
    assert doc["scenarios"] == 6 and doc["lost"] == 0 and doc["doubled"] == 0
    assert doc["violations"] == 0
    for key in ("latency_p50", "latency_p95", "latency_max"):
        assert doc[key] >= 0
    assert {"mean", "p50", "p95", "max"} <= set(doc["penalty"])
    assert "lost 0, sprayed twice 0" in text


@pytest.mark.parametrize("args, words", [
    (["--fail", "x@3"], "--fail"),
    (["--fail", "1-3"], "DRONE@SECONDS"),
    (["--fail", "7@3"], "1..3"),
    (["--fail", "0@3"], "1..3"),
    (["--fail", "1@-4"], ">= 0"),
    (["--battery-factor", "1=abc"], "--battery-factor"),
    (["--battery-factor", "1=-1"], "> 0"),
    (["--join", "1@nan"], "field '--join': time must be finite"),
    (["--join", "5@3"], "field '--join': drone must be one of 1..3"),
    (["--campaign", "0"], "--campaign"),
    (["--campaign", "3", "--fail", "1@2"], "draws its own events"),
])
def test_bad_options_one_line_exit_2(plan_file, tmp_path, capsys, args, words):
    code, _text, err = run(["simulate", plan_file, *args, "--out", tmp_path / "o"], capsys)
    assert code == 2
    assert words in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("doc, field_name", [
    ('{"events": [{"t": 1, "type": "explode", "drone": 1}]}', "events[0].type"),
    ('{"events": [{"t": 1, "type": "fail", "drone": 9}]}', "events[0].drone"),
    ('{"events": [{"t": -1, "type": "fail", "drone": 1}]}', "events[0].t"),
    ('{"events": [{"t": 1, "type": "battery", "drone": 1}]}', "events[0].factor"),
    ('{"events": [{"t": 1, "type": "fail", "drone": 1, "speed": 3}]}', "events[0].speed"),
    ('[{"t": 1, "type": "join", "drone": 1}, {"t": 2, "type": "join", "drone": 1}]',
     "events[1].drone"),
    ('{"events": [', "not valid JSON"),
])
def test_bad_scenario_names_file_and_field(plan_file, tmp_path, capsys, doc, field_name):
    sc = tmp_path / "bad.json"
    sc.write_text(doc)
    code, _text, err = run(["simulate", plan_file, "--scenario", sc, "--out", tmp_path / "o"],
                          capsys)
    assert code == 2 and "bad.json" in err and field_name in err
    assert len(err.strip().splitlines()) == 1


def test_plain_plan_without_events(tmp_path, capsys):
    path = tmp_path / "plan.json"
    write_plan_json(plan_for(field(n=12, m=2)), path)
    code, text, err = run(["simulate", path, "--out", tmp_path / "o"], capsys)
    assert code == 0, err
    assert "as planned" in text and "12/12 sprayed" in text and "(+0.0 s" in text
