"""The summaries: the text tables and the plain data (the web's) show the same figures."""

from __future__ import annotations

import numpy as np

from sprayplan.report import plan_summary, sortie_rows, sortie_table

from .sim_cases import limited_field, plan_for


def test_plan_summary_matches_the_sortie_table_and_the_metrics():
    plan = plan_for(limited_field(dose=0.2, tank=3.0))
    met, mission = plan.metrics, plan.mission
    rows = sortie_rows(plan)
    summary = plan_summary(plan)
    assert summary["sorties"] == rows and len(rows) == sum(len(r.sorties) for r in plan.routes)
    assert summary["totals"]["swaps"] == len(rows) - sum(1 for r in plan.routes if r.sorties)
    assert np.isclose(sum(r["litres"] for r in rows), mission.total_dose)
    assert np.isclose(summary["totals"]["litres"], mission.total_dose)
    for d in summary["drones"]:
        mine = [r for r in rows if r["drone"] == d["drone"]]
        assert np.isclose(d["litres"], sum(r["litres"] for r in mine))
        assert np.isclose(sum(r["time"] for r in mine) + d["swap_time"], d["working_time"])
    for r in rows:
        drone = mission.drones[r["drone"]]
        assert np.isclose(r["tank"] * drone.tank, r["litres"]) and r["tank"] <= 1 + 1e-9
        assert np.isclose(r["battery"] * drone.endurance, r["time"])
        assert np.isclose(r["landing"] - r["takeoff"], r["time"])
    table = sortie_table(plan).splitlines()
    for line, r in zip(table[2:], rows, strict=False):  # same rows, same order, from 1
        cells = line.split()
        assert [int(cells[0]), int(cells[1]), int(cells[2])] == [r["drone"] + 1, r["sortie"] + 1,
                                                                r["targets"]]
        assert float(cells[4]) == round(r["time"], 2)
    assert met.makespan > 0


def test_without_doses_litres_and_tank_shares_are_none():
    plan = plan_for(limited_field())
    summary = plan_summary(plan)
    assert summary["totals"]["litres"] is None
    assert all(r["litres"] is None and r["tank"] is None for r in summary["sorties"])
    assert all(d["litres"] is None for d in summary["drones"])
