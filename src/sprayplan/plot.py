"""Route maps (matplotlib): a top view and a 3D view, one colour per drone; drones and
sorties are numbered from 1. The 3D view draws the paths flown (with a flight-height model:
climb, level transit, descent); a geo-referenced map gets a scale bar and a north arrow;
a plan with many sorties gets one small panel per drone."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import ScalarFormatter

from .io.atomic import atomic_path
from .plan import Plan

PANELS_FROM = 12  # sorties in all from which each drone also gets its own panel
MAX_PANELS = 8


class _Formatter(ScalarFormatter):
    """Matplotlib's tick labels, without a "−0" (a tick at minus zero is zero)."""

    def __call__(self, x: float, pos: int | None = None) -> str:
        return str(super().__call__(0.0 if abs(x) < 1e-9 else x, pos))


def _tidy_ticks(ax: Any) -> None:
    for axis in (ax.xaxis, ax.yaxis, *((ax.zaxis,) if hasattr(ax, "zaxis") else ())):
        axis.set_major_formatter(_Formatter())


def drone_colours(m: int) -> list[tuple[float, float, float, float]]:
    cmap = plt.get_cmap("tab10" if m <= 10 else "tab20")
    return [cmap(k % cmap.N) for k in range(m)]


def _sortie_xyz(plan: Plan, sortie: Sequence[int]) -> np.ndarray:
    """The points of one sortie as flown: base, spray points, base; with a flight-height
    model every leg's climb, level transit and descent."""
    mission = plan.mission
    nodes = [0, *(t + 1 for t in sortie), 0]
    legs = mission.legs
    if legs is None:
        return mission.flight_points[nodes]
    parts = [legs.path(a, b) for a, b in zip(nodes[:-1], nodes[1:], strict=True)]
    return np.vstack([parts[0], *(p[1:] for p in parts[1:])])


_SORTIE_STYLES = ("-", "--", ":", "-.")


def sortie_colour(base: Any, sortie: int, count: int) -> tuple[float, float, float, float]:
    """The drone's colour, darker for its early sorties and lighter for its later ones."""
    r, g, b, a = matplotlib.colors.to_rgba(base)
    if count <= 1:
        return (r, g, b, a)
    f = -0.35 + 0.7 * sortie / (count - 1)  # -0.35 (darker) .. +0.35 (lighter)
    if f < 0:
        return (r * (1 + f), g * (1 + f), b * (1 + f), a)
    return (r + (1 - r) * f, g + (1 - g) * f, b + (1 - b) * f, a)


def _geo_furniture(ax: Any, plan: Plan) -> None:
    """Scale bar (a round length near a fifth of the width) and a north arrow; the local
    frame is East-North-Up, so north is up."""
    from matplotlib.offsetbox import AnchoredOffsetbox, AuxTransformBox, TextArea, VPacker
    from matplotlib.patches import Rectangle

    x0, x1 = ax.get_xlim()
    want = (x1 - x0) / 5
    if want <= 0:
        return
    p = 10 ** math.floor(math.log10(want))
    length = max(s * p for s in (1, 2, 5) if s * p <= want)
    bar = AuxTransformBox(ax.transData)
    bar.add_artist(Rectangle((0, 0), length, 0, fc="none", ec="k", lw=2.5))
    label = TextArea(f"{length:g} m", textprops={"fontsize": 7})
    box = VPacker(children=[bar, label], align="center", pad=0, sep=3)
    ax.add_artist(AnchoredOffsetbox(loc="lower right", child=box, frameon=False, pad=0.4))
    ax.annotate("N", xy=(0.05, 0.95), xytext=(0.05, 0.83), xycoords="axes fraction",
                ha="center", va="center", fontsize=9, fontweight="bold",
                arrowprops={"arrowstyle": "-|>", "color": "k", "lw": 1.2})
    geo = plan.mission.geo
    if geo is not None:
        ax.text(0.99, 0.99, f"base {geo.lat:.6f}° N, {geo.lon:.6f}° E" if geo.lat >= 0 and
                geo.lon >= 0 else f"base lat {geo.lat:.6f}°, lon {geo.lon:.6f}°",
                transform=ax.transAxes, ha="right", va="top", fontsize=7)


def draw_top(ax: plt.Axes, plan: Plan, title: str | None = None,
             drones: Sequence[int] | None = None) -> None:
    """Top view: each drone in its colour, each of its sorties in its own shade and line
    style, numbered next to its first tree (S1, S2, ...) when a drone flies several.
    ``drones``: only these (indices); the others' trees are drawn grey."""
    mission = plan.mission
    cols = drone_colours(mission.m)
    shown = set(range(mission.m) if drones is None else drones)
    pts = mission.flight_points
    for r in plan.routes:
        if r.drone not in shown:
            continue
        count = len(r.sorties)
        for si, s in enumerate(r.sorties):
            p = pts[[0, *(t + 1 for t in s), 0]]
            label = None
            if si == 0:
                label = f"drone {r.drone + 1}" + (f" ({count} sorties)" if count > 1 else "")
            colour = sortie_colour(cols[r.drone], si, count) if drones is None else \
                plt.get_cmap("tab10")(si % 10)  # a drone's own panel: one hue per sortie
            ax.plot(p[:, 0], p[:, 1], color=colour, lw=1.2 if mission.n <= 500 else 0.8,
                    ls=_SORTIE_STYLES[si % len(_SORTIE_STYLES)] if drones is None else "-",
                    label=label)
            if count > 1:
                ax.annotate(f"S{si + 1}", (p[1, 0], p[1, 1]), fontsize=6 if drones is None else 8,
                            color=colour, fontweight="bold" if drones is not None else None,
                            xytext=(3, 3), textcoords="offset points")
    mine = np.zeros(mission.n, dtype=bool)
    for r in plan.routes:
        if r.drone in shown:
            mine[list(r.targets)] = True
    size = 9 if mission.n <= 500 else 0.6
    ax.scatter(mission.targets[mine, 0], mission.targets[mine, 1], s=size,
               c="k" if mission.n <= 500 else "0.35" if drones is None else "0.6", zorder=1)
    if not mine.all():
        ax.scatter(mission.targets[~mine, 0], mission.targets[~mine, 1], s=size, c="0.8",
                   zorder=2)
    ax.scatter([mission.base[0]], [mission.base[1]], marker="s", s=70, c="red", zorder=4,
               label="base")
    ax.set_aspect("equal", adjustable="datalim")
    geo = mission.geo is not None
    ax.set_xlabel("east of the base (m)" if geo else "x (m)")
    ax.set_ylabel("north of the base (m)" if geo else "y (m)")
    _tidy_ticks(ax)
    if title:
        ax.set_title(title)
    ax.legend(loc="upper right" if not geo else "lower left", fontsize=7)
    if geo:
        _geo_furniture(ax, plan)


def draw_3d(ax: Any, plan: Plan) -> None:
    """3D view of the paths flown (with flight heights: climb, transit, descend)."""
    mission = plan.mission
    cols = drone_colours(mission.m)
    for r in plan.routes:
        for si, s in enumerate(r.sorties):
            p = _sortie_xyz(plan, s)
            ax.plot(p[:, 0], p[:, 1], p[:, 2], "-", lw=1.0 if mission.n <= 500 else 0.6,
                    color=sortie_colour(cols[r.drone], si, len(r.sorties)))
    t = mission.flight_points[1:]
    ax.scatter(t[:, 0], t[:, 1], t[:, 2], c="k", marker="o", s=6 if mission.n <= 500 else 1)
    if mission.heights is not None:  # the crowns under the spray points
        c = mission.targets
        ax.scatter(c[:, 0], c[:, 1], c[:, 2], c="green", marker="^", s=8, alpha=0.5)
    ax.scatter([mission.base[0]], [mission.base[1]], [mission.base[2]], c="red", marker="s", s=60)
    geo = mission.geo is not None
    ax.set_xlabel("east (m)" if geo else "x (m)")
    ax.set_ylabel("north (m)" if geo else "y (m)")
    ax.set_zlabel("up (m)" if geo else "z (m)")
    _tidy_ticks(ax)


def route_figure(plan: Plan, title: str | None = None) -> Figure:
    met = plan.metrics
    sorties = sum(len(r.sorties) for r in plan.routes)
    busy = [r.drone for r in plan.routes if r.sorties]
    many = sorties >= PANELS_FROM or (plan.mission.n >= 500 and sorties > len(busy))
    panels = busy[:MAX_PANELS] if many and len(busy) > 1 else []
    rows = 2 if panels else 1
    fig = plt.figure(figsize=(13, 6 * rows if not panels else 6 + 13 / max(4, len(panels))))
    grid = fig.add_gridspec(rows, max(2, len(panels)) if panels else 2,
                            height_ratios=[2.2, 1] if panels else None)
    half = max(1, len(panels) // 2) if panels else 1
    ax1 = fig.add_subplot(grid[0, :half] if panels else grid[0, 0])
    ax2 = fig.add_subplot(grid[0, half:] if panels else grid[0, 1], projection="3d")
    draw_top(ax1, plan, "top view")
    draw_3d(ax2, plan)
    ax2.set_title("3D view: the paths flown" if plan.mission.heights is not None else "3D view")
    for i, k in enumerate(panels):
        ax = fig.add_subplot(grid[1, i])
        draw_top(ax, plan, f"drone {k + 1}: {len(plan.routes[k].sorties)} sorties",
                 drones=[k])
        ax.set_xlabel("")
        ax.set_ylabel("")
        ax.tick_params(labelsize=6)
        legend = ax.get_legend()
        if legend is not None:
            legend.remove()
    head = title or plan.mission.name or "plan"
    more = f", {sorties} sorties" if sorties > len(plan.routes) else ""
    fig.suptitle(f"{head}\nmakespan {met.makespan:.1f} s, T_total {met.total:.1f} s, "
                 f"{plan.mission.m} drones, {plan.mission.n} targets{more}")
    fig.tight_layout()
    return fig


def save_figure(fig: Figure, path: str | os.PathLike[str], dpi: int = 110) -> None:
    """Save atomically and close the figure."""
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format=os.path.splitext(str(path))[1].lstrip(".") or "png")
    finally:
        plt.close(fig)
