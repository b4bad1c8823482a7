"""The solver process: receives jobs on a pipe, runs ``solve()``, sends progress and the plan back.

Messages from the parent: ``("job", job_id, payload)`` or ``("stop",)``. Messages to it:
``("progress", job_id, {...})``, ``("done", job_id, {"plan": plan_dict, "solver": {...}})``
and ``("error", job_id, kind, message)`` with kind ``input``, ``infeasible`` or ``internal``.
Payloads are plain JSON-able dicts (mission or plan JSON), so nothing but data crosses.
"""

from __future__ import annotations

import signal
import time
import traceback
from multiprocessing.connection import Connection
from typing import Any

from ..bounds import lower_bound
from ..errors import InfeasibleError, InputError
from ..io import mission_from_dict, plan_from_dict, plan_to_dict
from ..solvers import BOUND_SHARE, ProgressEvent, solve
from ..solvers.base import Throttle


class _Reporter:
    """A solver progress callback that forwards throttled events with the gap to a bound."""

    def __init__(self, conn: Connection, job_id: int, bound: float | None) -> None:
        self.conn, self.job_id, self.bound = conn, job_id, bound
        self.due = Throttle()

    def __call__(self, event: ProgressEvent) -> None:
        if not self.due(time.monotonic(), force=(event.fraction or 0.0) >= 1.0):
            return
        lb = event.lower_bound if event.lower_bound is not None else self.bound
        gap = event.best / lb - 1.0 if lb else None
        self.conn.send(("progress", self.job_id, {
            "iteration": int(event.iteration), "elapsed": float(event.elapsed),
            "best": float(event.best), "fraction": event.fraction,
            "lower_bound": lb, "gap": gap,
        }))


def run_job(conn: Connection, job_id: int, payload: dict[str, Any]) -> dict[str, Any]:
    """Execute one job; returns ``{"plan": plan_dict, "solver": {...}}``."""
    method = payload["method"]
    time_limit = payload.get("time_limit")
    seed = int(payload.get("seed", 0))
    t0 = time.perf_counter()
    if payload["kind"] == "plan":
        mission = mission_from_dict(payload["mission"])
        # the bound for the progress gaps, within the job's time limit (solve reuses it)
        share = None if time_limit is None else t0 + BOUND_SHARE * time_limit
        report = _Reporter(conn, job_id, lower_bound(mission, share))
        left = None if time_limit is None else \
            max(0.05, time_limit - (time.perf_counter() - t0))
        result = solve(mission, method, time_limit=left, seed=seed, progress=report)
        plan, iterations, extra = result.plan, result.iterations, {}
    elif payload["kind"] == "replan":
        from .replan import fail_drone

        parent, _ = plan_from_dict(payload["plan"])
        report = _Reporter(conn, job_id, None)
        plan, info = fail_drone(parent, int(payload["drone"]), float(payload["time"]),
                                method=method, time_limit=time_limit, seed=seed, progress=report)
        iterations, extra = int(info.pop("iterations")), {"replan": info}
    else:
        raise ValueError(f"unknown job kind {payload['kind']!r}")
    solver = {"method": method, "seed": seed, "time_limit": time_limit,
              "runtime": time.perf_counter() - t0, "iterations": iterations, **extra}
    return {"plan": plan_to_dict(plan, solver), "solver": solver}


def main(conn: Connection) -> None:
    """Worker loop; Ctrl-C is left to the server, which stops workers itself."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg[0] == "stop":
            return
        _, job_id, payload = msg
        try:
            out = run_job(conn, job_id, payload)
        except InputError as e:
            conn.send(("error", job_id, "input", str(e)))
        except InfeasibleError as e:
            conn.send(("error", job_id, "infeasible", str(e)))
        except Exception as e:  # report, keep serving
            conn.send(("error", job_id, "internal",
                       f"{type(e).__name__}: {e}\n{traceback.format_exc()}"))
        else:
            conn.send(("done", job_id, out))
