"""The link's clock: the offset from the vehicle's boot time to the controller's clock."""

from __future__ import annotations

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
