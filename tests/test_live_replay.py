"""The live campaign's scenarios replay: its plan is iteration-bounded (the same plan every
run, whatever the machine's load) and ``--only`` draws the very faults of the full run."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "live.py"


def _bench() -> ModuleType:
    spec = importlib.util.spec_from_file_location("live_bench", BENCH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_a_campaign_scenario_replays_with_the_same_plan_and_faults() -> None:
    b = _bench()
    plan1, todo1, names1 = b.campaign_setup(6, 6, seed=3)
    plan2, todo2, names2 = b.campaign_setup(6, 6, seed=3, only={4})
    assert [r.sorties for r in plan1.routes] == [r.sorties for r in plan2.routes]
    assert plan1.makespan == plan2.makespan
    assert len(todo1) == 6 and [i for i, _, _ in todo2] == [3]
    _, faults, ops = todo2[0]
    assert names2 == [names1[3]]
    assert b.describe(faults, ops) == b.describe(todo1[3][1], todo1[3][2])
    assert faults == todo1[3][1] and ops == todo1[3][2]
    # a different seed draws different scenarios over the same plan
    plan3, _, names3 = b.campaign_setup(6, 6, seed=4)
    assert [r.sorties for r in plan3.routes] == [r.sorties for r in plan1.routes]
    assert names3 != names1
