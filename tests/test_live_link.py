"""The link's clock: the offset from the vehicle's boot time to the controller's clock."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import pytest

from sprayplan.live._mav import ML
from sprayplan.live.clock import ScaledClock
from sprayplan.live.link import Link


class _Clock(ScaledClock):
    """A controller clock set by hand."""

    def __init__(self) -> None:
        super().__init__(1.0)
        self.t = 0.0

    def now(self) -> float:
        return self.t


class _Msg:
    def __init__(self, kind: str, boot: float | None = None, **fields: Any) -> None:
        self._kind = kind
        if boot is not None:
            self.time_boot_ms = round(boot * 1000.0)
        self.__dict__.update(fields)

    def get_type(self) -> str:
        return self._kind

    def get_srcSystem(self) -> int:  # pymavlink's name
        return 1


class _Conn:
    """Messages waiting in the socket, read by ``recv_match``."""

    def __init__(self) -> None:
        self.waiting: list[_Msg] = []

    def recv_match(self, blocking: bool = False, timeout: float | None = None) -> _Msg | None:
        return self.waiting.pop(0) if self.waiting else None

    def close(self) -> None:
        pass


def _heartbeat(armed: bool) -> _Msg:
    return _Msg("HEARTBEAT", type=ML.MAV_TYPE_QUADROTOR, custom_mode=3,
                base_mode=ML.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)


def _position(boot: float) -> _Msg:
    return _Msg("GLOBAL_POSITION_INT", boot, lat=0, lon=0, alt=0, relative_alt=0)


def _read(link: Link, clock: _Clock, at: float, *msgs: _Msg) -> list[float]:
    clock.t = at
    link.conn.waiting.extend(msgs)
    return [t for t, _ in link.pump()]


@pytest.fixture()
def link() -> Any:
    clock = _Clock()
    lk = Link(0, "udpin:127.0.0.1:0", clock)
    lk.conn.close()
    lk.conn = _Conn()
    yield lk, clock


def test_a_late_first_read_is_corrected_on_the_ground_and_kept_in_the_air(link: Any) -> None:
    """The vehicle's boot time runs on the controller's clock (offset 0). Its first report
    is read 3 s late (a loaded ground station): its times come 3 s ahead. A fresher read
    while it is disarmed puts them right (to within that read's own latency); once
    armed, the offset stays, whatever the reads (a leg's duration is the vehicle's own);
    disarmed again, a fresher read corrects it again."""
    lk, clock = link
    assert _read(lk, clock, 100.0, _position(97.0), _heartbeat(False)) == [100.0, 100.0]
    assert _read(lk, clock, 101.0, _position(100.99)) == [pytest.approx(101.0)]  # as fresh as it came
    assert lk.vehicle_now() == pytest.approx(101.0, abs=0.02)
    # armed after a late read of a heartbeat: that read's offset is kept in the air
    assert _read(lk, clock, 110.0, _position(107.0), _heartbeat(True))[0] \
        == pytest.approx(107.0, abs=0.02)
    got = _read(lk, clock, 120.0, _position(119.0), _position(119.5))
    assert got == [pytest.approx(119.0, abs=0.02), pytest.approx(119.5, abs=0.02)]
    assert lk.age(119.5) == pytest.approx(0.5, abs=0.02)


def test_the_offset_of_an_armed_vehicle_is_never_re_estimated(link: Any) -> None:
    """First heard armed (the ground station started mid-flight) and 2 s late: its times
    stay 2 s ahead, so the durations between its reports are exact; on the ground a fresh
    read brings them back onto the controller's clock."""
    lk, clock = link
    assert _read(lk, clock, 50.0, _position(48.0), _heartbeat(True)) == [50.0, 50.0]
    got = _read(lk, clock, 60.0, _position(60.0), _position(61.0))
    assert got == [pytest.approx(62.0), pytest.approx(63.0)]  # 1 s apart, as sent
    _read(lk, clock, 61.0, _heartbeat(False))
    assert _read(lk, clock, 70.0, _position(70.0)) == [pytest.approx(70.0)]


class _Paced(_Clock):
    """The hand-set clock, recording how far behind the reports it has still to handle
    each read of a link says the ground station is (``PacedClock.beat``)."""

    def __init__(self) -> None:
        super().__init__()
        self.behind: list[float] = []

    def beat(self, side: int = 1, behind: float = 0.0) -> None:
        self.behind.append(behind)


class _Replying(_Conn):
    """A vehicle that acknowledges after ``polls`` reads, each read 0.1 s after the last."""

    def __init__(self, clock: _Clock, polls: int, reply: _Msg) -> None:
        super().__init__()
        self.clock, self.polls, self.reply = clock, polls, reply
        self.mav = SimpleNamespace(command_long_send=lambda *args: None)

    def recv_match(self, blocking: bool = False, timeout: float | None = None) -> _Msg | None:
        if blocking:
            self.clock.t += 0.1
            self.polls -= 1
            if self.polls == 0:
                return self.reply
        return super().recv_match()


class _Reporting(_Conn):
    """A vehicle whose position reports, one each read, are as fresh as the read."""

    def __init__(self, clock: _Clock) -> None:
        super().__init__()
        self.clock, self.sent = clock, 0

    def recv_match(self, blocking: bool = False, timeout: float | None = None) -> _Msg | None:
        if not self.waiting and self.sent < 1000:
            self.sent += 1
            self.waiting.append(_position(self.clock.t))
            return super().recv_match()
        return None


def test_a_wait_for_a_reply_hands_on_the_other_drones_reports() -> None:
    """Drone 1 waits 3 s for a command's acknowledgement while drone 2 reports at every
    read: each of drone 2's reports is handed on (``Link.hand_on``, the control loop's) as
    it is read, in order, so none queue, and no read says the ground station is behind
    them (queued, they aged by the whole wait: a paced clock then runs at real speed, the
    wait's timeout in vehicle seconds with it)."""
    clock = _Paced()
    links = []
    for k in range(2):
        lk = Link(k, "udpin:127.0.0.1:0", clock)
        lk.conn.close()
        links.append(lk)
    a, b = links
    a.others, b.others = [b], [a]
    a.conn = _Replying(clock, 30, _Msg("COMMAND_ACK", command=176, result=0))
    b.conn = _Reporting(clock)
    handed: list[float] = []

    def hand_on() -> None:
        while b.events:
            handed.append(b.events.popleft()[0])

    b.hand_on = hand_on
    a.timeout = 10.0
    assert a.command(176, 1, 17) == 0
    assert clock.t == pytest.approx(3.0)
    assert len(handed) >= 30 and handed == sorted(handed) and not b.events
    assert max(clock.behind) < 0.15, max(clock.behind)


def test_the_control_loop_takes_reports_handed_on_but_not_during_a_re_plan() -> None:
    """What the control loop does with a drone's reports handed on during another's wait:
    it handles them in order, no battery decision meanwhile (a decision would start an
    exchange of its own inside the wait), the battery check owed taken after the wait on
    the last report; during a re-plan it leaves them queued (the re-plan reads each link
    in its own order)."""
    from collections import deque

    from sprayplan.live.control import MissionControl, _Drone

    mc = MissionControl.__new__(MissionControl)
    mc._replanning = mc._handing = mc._draining = False
    mc._recheck = set()
    handled: list[tuple[int, float, bool]] = []
    mc._handle = lambda st, t, msg: handled.append((st.k, t, mc._draining))  # type: ignore[method-assign]
    st = _Drone(1, SimpleNamespace(events=deque([(1.0, "a"), (2.0, "b")])), [])  # type: ignore[arg-type]
    mc.drones = [_Drone(0, None, []), st]  # type: ignore[arg-type]
    mc._replanning = True
    mc._hand_on(st)
    assert handled == [] and len(st.link.events) == 2
    mc._replanning = False
    mc._hand_on(st)
    assert handled == [(1, 1.0, True), (1, 2.0, True)] and not st.link.events
    assert not mc._draining and mc._recheck == {1}
    checks: list[float] = []
    mc._check_battery = lambda st, t: checks.append(t)  # type: ignore[method-assign]
    st.phase, st.pct, st.pct_at = "air", 50, 2.0
    mc._owed_checks()
    assert checks == [2.0] and not mc._recheck
