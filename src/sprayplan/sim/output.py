"""What a simulation shows: the timeline (``sprayplan.timeline/1``), a Gantt-style chart and a
map of the flown routes (the formats ``timeline``, ``timeline_png`` and ``flown_png`` of
:mod:`sprayplan.formats` write them), and the lines the command line prints."""

from __future__ import annotations

import math
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ..plot import drone_colours
from .check import HistoryReport
from .engine import History

FORMAT = "sprayplan.timeline/1"
KIND_COLOURS = {"fly": "#9ecae1", "spray": "#31a354", "swap": "#969696", "aborted": "#e6550d",
                "hold": "#fdd0a2"}


def _f(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def timeline_dict(h: History, report: HistoryReport | None = None) -> dict[str, Any]:
    mission = h.plan.mission
    out: dict[str, Any] = {
        "format": FORMAT,
        "mission": mission.name,
        "targets": mission.n,
        "drones_count": mission.m,
        "planned_makespan": h.planned,
        "completion": h.completion,
        "penalty": h.penalty,
        "sprays": [{"target": s.target, "drone": s.drone, "t": s.t, "end": s.end}
                   for s in h.sprays],
        "unserved": list(h.unserved),
        "aborted": [{"target": x, "drone": k, "t": t} for x, k, t in h.aborted],
        "events": h.events,
        "replans": [{
            "t": r.t, "latency": r.latency, "makespan": _f(r.makespan), "remaining": r.remaining,
            "unserved": r.unserved, "rounds": r.rounds, "moves": r.moves,
            "plans": [{"drone": p.drone, "first": p.first, "sorties": p.sorties,
                       "finish": _f(p.finish), "home_first": p.home_first} for p in r.plans],
            "positions": {str(k): v for k, v in r.positions.items()},
        } for r in h.replans],
        "drones": [{
            "drone": k, "failed_at": h.failed.get(k), "joined_at": h.joins.get(k),
            "factors": [[t, f] for t, f in h.factors[k]],
            "segments": [s.to_dict() for s in segs],
        } for k, segs in enumerate(h.segments)],
    }
    if report is not None:
        out["check"] = {"lost": report.lost, "doubled": report.doubled,
                        "violations": report.violations,
                        "reserve_breaches": [{"drone": k, "t": t, "battery": b}
                                             for k, t, b in report.reserve_breaches]}
    return out


def gantt_figure(h: History) -> Figure:
    """One row per drone: fly, spray, swap bars; failures, joins and re-plans marked."""
    mission = h.plan.mission
    m = mission.m
    fig, ax = plt.subplots(figsize=(13, 1.2 + 0.7 * m))
    for k, segs in enumerate(h.segments):
        for kind in ("fly", "spray", "swap", "hold", "aborted"):
            bars = [(s.t0, s.t1 - s.t0) for s in segs
                    if (s.kind == kind and not s.aborted) or (kind == "aborted" and s.aborted)]
            if bars:
                ax.broken_barh(bars, (k - 0.35, 0.7), facecolors=KIND_COLOURS[kind],
                               edgecolors="none")
        if k in h.failed:
            ax.plot([h.failed[k]], [k], marker="X", ms=12, color="red", zorder=5)
        if k in h.joins:
            ax.plot([h.joins[k]], [k], marker=">", ms=10, color="black", zorder=5)
    for r in h.replans:
        ax.axvline(r.t, color="purple", lw=0.8, ls=":")
    ax.axvline(h.planned, color="black", lw=1.0, ls="--")
    ax.text(h.planned, m - 0.45, " planned makespan", fontsize=8, va="bottom")
    ax.set_yticks(range(m))
    ax.set_yticklabels([f"drone {k + 1}" for k in range(m)])
    ax.set_ylim(m - 0.4, -0.6)
    ax.set_xlabel("time (s)")
    handles: list[Any] = [Patch(color=c, label=k) for k, c in KIND_COLOURS.items()]
    handles += [plt.Line2D([], [], color="red", marker="X", ls="", label="failure"),
                plt.Line2D([], [], color="purple", ls=":", label="re-plan")]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    sprayed = len({s.target for s in h.sprays})
    ax.set_title(f"{mission.name or 'mission'}: {sprayed}/{mission.n} sprayed, "
                 f"completion {h.completion:.1f} s (planned {h.planned:.1f} s)")
    fig.tight_layout()
    return fig


def map_figure(h: History) -> Figure:
    """Top view: the original plan (thin dashed), what each drone flew (solid), failure
    points, re-plan start points and unserved targets."""
    mission = h.plan.mission
    cols = drone_colours(mission.m)
    fp = np.asarray(mission.flight_points)
    fig, ax = plt.subplots(figsize=(9, 8))
    for r in h.plan.routes:
        for s in r.sorties:
            p = fp[[0, *(x + 1 for x in s), 0]]
            ax.plot(p[:, 0], p[:, 1], color=cols[r.drone], lw=0.6, ls="--", alpha=0.45)
    for k, segs in enumerate(h.segments):
        fly = [g for g in segs if g.kind == "fly"]
        for i, g in enumerate(fly):
            ax.plot([g.p0[0], g.p1[0]], [g.p0[1], g.p1[1]], color=cols[k], lw=1.6,
                    label=f"drone {k + 1} flown" if i == 0 else None)
    for k, t in h.failed.items():
        segs = h.segments[k]
        if segs:
            p = segs[-1].p1
            ax.plot([p[0]], [p[1]], marker="X", ms=13, color="red", zorder=6)
            ax.annotate(f"{k} fails {t:.0f} s", (p[0], p[1]), fontsize=7, color="red",
                        xytext=(4, 4), textcoords="offset points")
    for rp in h.replans:
        for pos in rp.positions.values():
            ax.plot([pos[0]], [pos[1]], marker="o", ms=5, mfc="none", color="purple", zorder=5)
    sprayed = np.array(sorted({s.target for s in h.sprays}), dtype=np.int64)
    if sprayed.size:
        ax.scatter(mission.targets[sprayed, 0], mission.targets[sprayed, 1], s=8, c="k", zorder=4)
    if h.unserved:
        u = np.asarray(h.unserved)
        ax.scatter(mission.targets[u, 0], mission.targets[u, 1], s=40, facecolors="none",
                   edgecolors="red", zorder=4, label="unserved")
    ax.scatter([mission.base[0]], [mission.base[1]], marker="s", s=70, c="red", zorder=7,
               label="base")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("flown (solid) and originally planned (dashed) routes; "
                 "o = re-plan start, X = failure", fontsize=9)
    ax.legend(loc="best", fontsize=7)
    fig.tight_layout()
    return fig


# text for the command line ---------------------------------------------------------------------
def event_lines(h: History) -> list[str]:
    return [f"t={e['t']:8.1f} s  {e['message']}" for e in h.events]


def coverage_line(h: History, report: HistoryReport) -> str:
    n = h.plan.mission.n
    sprayed = len({s.target for s in h.sprays})
    pen = h.penalty
    rel = f", {pen / h.planned:+.1%}" if h.planned > 0 else ""
    lat = [r.latency for r in h.replans]
    lat_txt = (f"; {len(lat)} re-plans, latency max {max(lat) * 1000:.0f} ms" if lat else "")
    return (f"coverage: {sprayed}/{n} sprayed, {len(h.unserved)} unserved, "
            f"{len(report.lost)} lost, {len(report.doubled)} sprayed twice; completion "
            f"{h.completion:.1f} s vs {h.planned:.1f} s planned ({pen:+.1f} s{rel}){lat_txt}")


def campaign_lines(c: Any) -> list[str]:
    p, r = c.penalty, c.penalty_rel
    lat = c.latency
    return [
        f"campaign: {c.scenarios} scenarios (seed {c.seed}), {c.replans} re-plans, "
        f"wall time {c.wall_time:.1f} s",
        f"  lost {c.lost}, sprayed twice {c.doubled}, checker findings {c.violations}, "
        f"unserved (no drone left could reach) {c.unserved}, reserve breaches "
        f"{c.reserve_breaches}",
        f"  completion penalty vs the failure-free plan: mean {p['mean']:.1f} s "
        f"({r['mean']:+.1%}), p50 {p['p50']:.1f} s, p95 {p['p95']:.1f} s ({r['p95']:+.1%}), "
        f"max {p['max']:.1f} s",
        f"  re-plan latency: p50 {lat['p50'] * 1000:.1f} ms, p95 {lat['p95'] * 1000:.1f} ms, "
        f"max {lat['max'] * 1000:.1f} ms (budget {c.budget * 1000:.0f} ms, {c.rounds} rounds)",
    ]
