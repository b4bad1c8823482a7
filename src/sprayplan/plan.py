"""Plans: which drone flies which sorties, and the metrics they give."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .mission import Mission

Sortie = tuple[int, ...]


@dataclass(frozen=True)
class Route:
    """One drone's work: an ordered list of sorties, each leaving and re-joining the base."""

    drone: int
    sorties: tuple[Sortie, ...] = ()

    @property
    def targets(self) -> tuple[int, ...]:
        """Every target the drone sprays, in order."""
        return tuple(t for s in self.sorties for t in s)


@dataclass(frozen=True)
class SortieTimes:
    """When one sortie takes off and lands, seconds from the drone's first takeoff."""

    drone: int
    sortie: int
    takeoff: float
    landing: float


@dataclass(frozen=True)
class Visit:
    """One spray in a plan's schedule; times are seconds from the drone's first takeoff."""

    drone: int
    sortie: int
    seq: int
    target: int
    arrive: float
    depart: float


@dataclass(frozen=True)
class Metrics:
    """Per-drone times and the plan's summary figures (seconds)."""

    working_time: tuple[float, ...]  # flight + spray + swaps between sorties
    flight_time: tuple[float, ...]
    spray_time: tuple[float, ...]
    sortie_times: tuple[tuple[float, ...], ...]  # flight + spray of each sortie
    makespan: float
    total: float
    spread: float
    lower_bound: float | None = None
    swap_time: tuple[float, ...] = ()  # per drone: swap_time x (sorties - 1)
    sortie_litres: tuple[tuple[float, ...], ...] = ()  # dose carried by each sortie

    @property
    def gap(self) -> float | None:
        """Relative gap of the makespan to the lower bound (0.05 = 5 %), when one is known."""
        if self.lower_bound is None or self.lower_bound <= 0:
            return None
        return self.makespan / self.lower_bound - 1.0


@dataclass(frozen=True, eq=False)
class Plan:
    """A complete assignment: one Route per drone of the mission, in drone order."""

    mission: Mission
    routes: tuple[Route, ...]
    lower_bound: float | None = None
    info: dict[str, object] = field(default_factory=dict, compare=False)
    # the flown legs of each (drone, sortie) asked for: metrics and schedules share them
    _legs: dict[tuple[int, Sortie], np.ndarray] = field(default_factory=dict, init=False,
                                                         repr=False, compare=False)

    @classmethod
    def from_sorties(
        cls,
        mission: Mission,
        sorties: Sequence[Sequence[Sequence[int]]],
        lower_bound: float | None = None,
        info: dict[str, object] | None = None,
    ) -> Plan:
        """From ``sorties[drone][sortie] = [target, ...]``; drones beyond the list stay grounded."""
        routes = []
        for k in range(mission.m):
            ss = sorties[k] if k < len(sorties) else ()
            routes.append(Route(k, tuple(tuple(int(t) for t in s) for s in ss if len(s))))
        return cls(mission, tuple(routes), lower_bound, dict(info or {}))

    @classmethod
    def from_tours(
        cls, mission: Mission, tours: Iterable[Sequence[int]], lower_bound: float | None = None
    ) -> Plan:
        """One sortie per drone: ``tours[drone] = [target, ...]``."""
        return cls.from_sorties(mission, [[t] for t in tours], lower_bound)

    def with_lower_bound(self, lower_bound: float | None) -> Plan:
        return self.derived(self.routes, lower_bound, self.info)

    def derived(self, routes: tuple[Route, ...], lower_bound: float | None,
                info: dict[str, object]) -> Plan:
        """A plan of the same mission that shares this one's flown legs already timed."""
        out = Plan(self.mission, routes, lower_bound, dict(info))
        object.__setattr__(out, "_legs", self._legs)
        return out

    def oriented(self) -> Plan:
        """The plan with every vehicle-model sortie flown in its quicker direction.

        Under the vehicle model a sortie's two directions take different times; solvers
        plan on the symmetric cost, whose sum is their mean, so the quicker one is never
        slower than what the solver saw (on the matrices' 90° turns; the times compared
        here are the real ones). Paper-model plans are returned unchanged."""
        if not any(d.flies_vehicle for d in self.mission.drones):
            return self
        routes = []
        changed = False
        for r in self.routes:
            sorties = []
            for s in r.sorties:
                back = tuple(reversed(s))
                if len(s) > 1 and sum(self.sortie_time(r.drone, back)) \
                        < sum(self.sortie_time(r.drone, s)) * (1 - 1e-12):
                    sorties.append(back)
                    changed = True
                else:
                    sorties.append(s)
            routes.append(Route(r.drone, tuple(sorties)))
        if not changed:
            return self
        return self.derived(tuple(routes), self.lower_bound, self.info)

    @property
    def tours(self) -> list[list[int]]:
        """Per drone, the targets in flying order (sorties concatenated)."""
        return [list(r.targets) for r in self.routes]

    def sortie_time(self, drone: int, sortie: Sequence[int]) -> tuple[float, float]:
        """(flight, spray) seconds of one sortie flown by ``drone``."""
        if not len(sortie):
            return 0.0, 0.0
        flight = float(self.sortie_legs(drone, sortie).sum())
        spray = float(self.mission.hold_time[np.asarray(sortie, dtype=np.int64)].sum())
        return flight, spray

    def sortie_legs(self, drone: int, sortie: Sequence[int]) -> np.ndarray:
        """Seconds of each leg of one sortie, base to base, as flown: the leg times with
        the real turn at every stop (``Mission.route_leg_times``); read-only."""
        key = (drone, tuple(int(t) for t in sortie))
        got = self._legs.get(key)
        if got is None:
            nodes = np.concatenate([[0], np.asarray(sortie, dtype=np.int64) + 1, [0]])
            got = np.asarray(self.mission.route_leg_times(drone, nodes), dtype=np.float64)
            got.setflags(write=False)
            self._legs[key] = got
        return got

    def sortie_litres(self, sortie: Sequence[int]) -> float:
        """Litres one sortie sprays (its tank load)."""
        return float(self.mission.dose[np.asarray(sortie, dtype=np.int64)].sum()) if len(sortie) \
            else 0.0

    @cached_property
    def metrics(self) -> Metrics:
        flights, sprays, works, per_sortie, swaps, litres = [], [], [], [], [], []
        for r in self.routes:
            f_sum = s_sum = 0.0
            times = []
            for s in r.sorties:
                f, sp = self.sortie_time(r.drone, s)
                f_sum += f
                s_sum += sp
                times.append(f + sp)
            sw = self.mission.drones[r.drone].swap_time * max(0, len(r.sorties) - 1) \
                if r.drone < self.mission.m else 0.0
            flights.append(f_sum)
            sprays.append(s_sum)
            works.append(f_sum + s_sum + sw)
            swaps.append(sw)
            per_sortie.append(tuple(times))
            litres.append(tuple(self.sortie_litres(s) for s in r.sorties))
        w = np.asarray(works) if works else np.zeros(1)
        # the spread is over the drones that fly: an idle drone's 0 s is no imbalance
        busy = np.asarray([x for x, r in zip(works, self.routes, strict=True) if r.sorties]) \
            if any(r.sorties for r in self.routes) else w
        return Metrics(
            working_time=tuple(works),
            flight_time=tuple(flights),
            spray_time=tuple(sprays),
            sortie_times=tuple(per_sortie),
            makespan=float(w.max()),
            total=float(w.sum()),
            spread=float(busy.max() - busy.min()),
            lower_bound=self.lower_bound,
            swap_time=tuple(swaps),
            sortie_litres=tuple(litres),
        )

    @property
    def makespan(self) -> float:
        return self.metrics.makespan

    def schedule(self) -> list[Visit]:
        """Every spray with its arrival and departure time, drone by drone; a drone's next
        sortie takes off ``swap_time`` after the previous one lands."""
        visits: list[Visit] = []
        for r in self.routes:
            swap = self.mission.drones[r.drone].swap_time
            clock = 0.0
            for si, s in enumerate(r.sorties):
                if si:
                    clock += swap
                legs = self.sortie_legs(r.drone, s).tolist()
                for q, tgt in enumerate(s):
                    clock += float(legs[q])
                    dep = clock + float(self.mission.hold_time[tgt])
                    visits.append(Visit(r.drone, si, q, tgt, clock, dep))
                    clock = dep
                clock += float(legs[len(s)])
        return visits

    def sortie_schedule(self) -> list[SortieTimes]:
        """Takeoff and landing of every sortie: each takes off ``swap_time`` after the
        drone's previous landing; the last landing is the drone's working time."""
        out: list[SortieTimes] = []
        met = self.metrics
        for k, r in enumerate(self.routes):
            swap = self.mission.drones[r.drone].swap_time
            clock = 0.0
            for si, t in enumerate(met.sortie_times[k]):
                if si:
                    clock += swap
                out.append(SortieTimes(r.drone, si, clock, clock + t))
                clock += t
        return out
