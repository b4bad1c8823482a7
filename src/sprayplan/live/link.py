"""One vehicle's MAVLink link, ground-station side: telemetry, the mission protocol, commands.

Times: every message gets the vehicle's time, from the ``time_boot_ms`` of the last message
that carries one, moved onto the controller's clock by an offset: the freshest read seen
(the largest boot time less the controller's time at its read), re-estimated at every read
while the vehicle is disarmed and kept while it is armed (a leg's or a spray's duration in
the record comes from the vehicle's clock alone). So events are timed by the vehicle's
clock, also when it runs faster than real time (the emulator), and not by when the ground
station got round to reading them; and a first read that came late (a loaded ground
station) no longer puts that vehicle's times seconds ahead of the others' for the flight.
"""

from __future__ import annotations

import logging
import select
import socket
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..export.items import Item
from ._mav import ML, mavutil
from .clock import ScaledClock

log = logging.getLogger("sprayplan")
GCS_SYSID = 255
READ_WINDOW = 8  # read-back requests in flight at once
MISSION_RESULTS = {v.name: k for k, v in ML.enums["MAV_MISSION_RESULT"].items()}


class LinkError(Exception):
    """A protocol exchange failed (timeout, refusal, mismatch)."""


@dataclass
class Telemetry:
    """What the ground station last heard from a vehicle (None: not yet)."""

    heard: float | None = None  # controller time of the last message
    heartbeat: float | None = None
    armed: bool = False
    mode: int | None = None
    lat: float | None = None
    lon: float | None = None
    alt: float | None = None  # AMSL, metres
    relative_alt: float | None = None
    battery: int | None = None  # percent
    battery_at: float = 0.0  # vehicle time of that report
    ekf_flags: int | None = None
    gps_fix: int | None = None
    home: tuple[float, float, float] | None = None
    current: int | None = None
    servo: list[int] = field(default_factory=list)
    texts: list[str] = field(default_factory=list)


def to_mission_int(seq: int, it: Item, current: bool = False) -> dict[str, Any]:
    """An exporter Item as MISSION_ITEM_INT fields."""
    return {"seq": seq, "frame": it.frame, "command": it.command, "current": int(current),
            "autocontinue": 1, "param1": it.params[0], "param2": it.params[1],
            "param3": it.params[2], "param4": it.params[3],
            "x": round(float(it.lat * 1e7)), "y": round(float(it.lon * 1e7)), "z": float(it.alt)}


def _same(a: dict[str, Any], msg: Any) -> str | None:
    """None if the read-back item matches what was sent, else what differs."""
    for k in ("seq", "frame", "command", "x", "y"):
        if int(getattr(msg, k)) != int(a[k]):
            return f"{k} {getattr(msg, k)} != {a[k]}"
    for k in ("param1", "param2", "param3", "param4", "z"):
        got, want = float(getattr(msg, k)), float(a[k])
        if abs(got - want) > 1e-3 * max(1.0, abs(want)):
            return f"{k} {got} != {want}"
    return None


class Link:
    """The link to drone ``drone`` (0-based) at ``address`` (a pymavlink connection string:
    ``udp:127.0.0.1:14550`` listens for a vehicle sending there, ``tcp:HOST:PORT`` connects)."""

    def __init__(self, drone: int, address: str, clock: ScaledClock, *,
                 timeout: float | None = None) -> None:
        self.drone = drone
        self.address = address
        self.clock = clock
        # seconds of the vehicle's time (the clock's) per protocol step: by default 5 s of
        # wall time at the clock's speed, so a sped-up emulator under load is not taken for
        # a vehicle that stopped answering (a drone declared out while it flies on is worse
        # than a late answer)
        self.timeout = 5.0 * clock.scale if timeout is None else timeout
        try:
            self.conn = mavutil.mavlink_connection(address, source_system=GCS_SYSID,
                                                   source_component=190, autoreconnect=True)
        except Exception as e:
            raise LinkError(f"drone {drone + 1}: cannot open {address}: {e}") from None
        sock = getattr(self.conn, "port", None)
        if sock is not None and hasattr(sock, "setsockopt"):  # room for bursts of telemetry
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
            except OSError:
                pass
        self.others: list[Link] = []  # links read while this one waits
        # called after this link was read while another one waits for a reply (``_wait``):
        # the control loop takes its reports then, so none queue meanwhile
        self.hand_on: Callable[[], None] | None = None
        self.sysid: int | None = None
        self.t = Telemetry()
        self.events: deque[tuple[float, Any]] = deque()
        self._offset: float | None = None
        self._vt = 0.0
        self.reply_time = 0.0  # the vehicle's time of the last awaited reply (e.g. COMMAND_ACK)
        # tells a paced emulator's clock the ground station runs (emulator.PacedClock)
        self._beat: Callable[..., None] | None = getattr(clock, "beat", None)
        # the least (controller time - message time) seen: how far the vehicle's times run
        # ahead of the controller's clock (the latency of the read that fixed the offset)
        self.skew = float("inf")

    # receiving --------------------------------------------------------------------------
    def vehicle_time(self) -> float:
        """The vehicle's time of the last message, on the controller's clock."""
        return self._vt

    def vehicle_now(self) -> float:
        """The vehicle's time now, on the controller's clock (as ``vehicle_time``)."""
        return self.clock.now() - (self.skew if self.skew < float("inf") else 0.0)

    def age(self, t: float) -> float:
        """Seconds of the vehicle's time since it sent a message of time t, as of now."""
        return max(0.0, self.vehicle_now() - t)

    def _reoffset(self, offset: float) -> None:
        """Take ``offset`` when it is the first or a fresher one (larger: that read came
        sooner after its message was sent); the times already given move with it."""
        if self._offset is None:
            self._offset = offset
            return
        shift = offset - self._offset
        if shift <= 0.0:
            return
        self._offset = offset
        self._vt -= shift
        self.skew += shift

    def _stamp(self, msg: Any) -> float:
        tb = getattr(msg, "time_boot_ms", None)
        if tb is not None:
            v = float(tb) / 1000.0
            if self._offset is None:
                self._offset = v - self.clock.now()
            self._vt = v - self._offset
        elif self._offset is None:
            self._vt = self.clock.now()
        return self._vt

    def _update(self, t: float, msg: Any) -> None:
        k = msg.get_type()
        tel = self.t
        tel.heard = self.clock.now()
        if k == "HEARTBEAT":
            if msg.type == ML.MAV_TYPE_GCS:
                return
            tel.heartbeat = tel.heard
            tel.armed = bool(msg.base_mode & ML.MAV_MODE_FLAG_SAFETY_ARMED)
            tel.mode = int(msg.custom_mode)
        elif k == "GLOBAL_POSITION_INT":
            tel.lat, tel.lon = msg.lat / 1e7, msg.lon / 1e7
            tel.alt, tel.relative_alt = msg.alt / 1000.0, msg.relative_alt / 1000.0
        elif k == "BATTERY_STATUS" or k == "SYS_STATUS":
            if msg.battery_remaining >= 0:
                tel.battery, tel.battery_at = int(msg.battery_remaining), t
        elif k == "EKF_STATUS_REPORT":
            tel.ekf_flags = int(msg.flags)
        elif k == "GPS_RAW_INT":
            tel.gps_fix = int(msg.fix_type)
        elif k == "HOME_POSITION":
            tel.home = (msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
        elif k == "MISSION_CURRENT":
            tel.current = int(msg.seq)
        elif k == "SERVO_OUTPUT_RAW":
            tel.servo = [int(getattr(msg, f"servo{i}_raw")) for i in range(1, 17)]
        elif k == "STATUSTEXT":
            tel.texts.append(str(msg.text))

    def pump(self, wait: float = 0.0) -> list[tuple[float, Any]]:
        """Read every message waiting (up to ``wait`` wall seconds for the first); each is
        applied to the telemetry and queued in ``events``. Returns the new ones."""
        batch: list[Any] = []
        msg = self.conn.recv_match(blocking=wait > 0, timeout=wait if wait > 0 else None)
        while msg is not None:
            if msg.get_type() != "BAD_DATA":
                batch.append(msg)
            msg = self.conn.recv_match(blocking=False)
        if self._offset is None or not self.t.armed:
            # the clock offset from the freshest message read (a backlog that waited in the
            # socket would put every later time behind the vehicle's)
            boot = [float(m.time_boot_ms) / 1000.0 for m in batch
                    if getattr(m, "time_boot_ms", None) is not None
                    and (self.sysid is None or m.get_srcSystem() == self.sysid)]
            if boot:
                self._reoffset(max(boot) - self.clock.now())
        out: list[tuple[float, Any]] = []
        now = self.clock.now()
        for msg in batch:
            src = msg.get_srcSystem()
            if self.sysid is None and msg.get_type() == "HEARTBEAT" \
                    and msg.type != ML.MAV_TYPE_GCS:
                self.sysid = src
            if self.sysid is None or src == self.sysid:
                t = self._stamp(msg)
                self.skew = min(self.skew, now - t)
                self._update(t, msg)
                out.append((t, msg))
        self.events.extend(out)
        if self._beat is not None:  # alive, and how far behind the vehicles' reports
            self._beat(behind=max([lk.age(lk.events[0][0]) for lk in (self, *self.others)
                                   if lk.events], default=0.0))
        return out

    def _wait(self, pred: Callable[[Any], bool], what: str,
              on: Callable[[Any], None] | None = None,
              resend: Callable[[], None] | None = None, every: float = 0.5) -> Any:
        """Pump until a message satisfies ``pred``; ``resend`` repeats the request every
        ``every`` wall seconds (a datagram may be lost). The timeout is in the vehicle's
        time (the clock's), and checked only after every message waiting was read: a
        loaded ground station does not miss a reply that came in time. The other links
        are read meanwhile and their reports handed on (``hand_on``): queued, they would
        age, and a paced clock runs at real speed while the ground station is that far
        behind (``PacedClock``'s lead), this timeout with it."""
        deadline = self.clock.now() + self.timeout
        again = time.monotonic() + every
        while True:
            for t, msg in self.pump(wait=0.005):
                if on is not None:
                    on(msg)
                if pred(msg):
                    self.reply_time = t
                    return msg
            for o in self.others:
                o.pump()
                if o.hand_on is not None:
                    o.hand_on()
            if self.clock.now() > deadline:
                break
            if resend is not None and time.monotonic() > again:
                resend()
                again = time.monotonic() + every
        raise LinkError(f"drone {self.drone + 1}: no {what} within {self.timeout:g} s")

    # sending -----------------------------------------------------------------------------
    @property
    def target(self) -> int:
        return self.sysid if self.sysid is not None else self.drone + 1

    def wait_heartbeat(self, timeout: float) -> bool:
        deadline = self.clock.now() + timeout * self.clock.scale
        while self.clock.now() < deadline:
            self.pump(wait=0.02)
            if self.t.heartbeat is not None:
                return True
        return False

    def command(self, command: int, *params: float) -> int:
        """COMMAND_LONG; returns the COMMAND_ACK result (MAV_RESULT)."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self.pump()
        tries = [0]

        def send() -> None:
            self.conn.mav.command_long_send(self.target, 1, command, tries[0], *p)
            tries[0] = min(tries[0] + 1, 255)

        send()
        ack = self._wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
                         f"COMMAND_ACK for command {command}", resend=send)
        return int(ack.result)

    def send_command(self, command: int, *params: float, confirmation: int = 0) -> None:
        """COMMAND_LONG without waiting for its acknowledgement."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(self.target, 1, command, confirmation, *p)

    def set_mode(self, custom_mode: int) -> bool:
        res = self.command(ML.MAV_CMD_DO_SET_MODE, ML.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                           custom_mode)
        return res == ML.MAV_RESULT_ACCEPTED

    def request_home(self) -> None:
        self.conn.mav.command_long_send(self.target, 1, ML.MAV_CMD_GET_HOME_POSITION, 0,
                                        0, 0, 0, 0, 0, 0, 0)

    # the mission protocol -----------------------------------------------------------------
    def upload_verified(self, items: Sequence[dict[str, Any]]) -> None:
        """Upload, read back and compare item by item; raise LinkError on any refusal,
        timeout or difference (``upload_verified_all`` for one vehicle)."""
        err = upload_verified_all([(self, items)])[0]
        if err is not None:
            raise err

    def close(self) -> None:
        self.conn.close()


class _Transfer:
    """One vehicle's upload then read-back, as a state machine driven by its messages (so
    several vehicles' transfers run at once): MISSION_COUNT, each MISSION_REQUEST_INT
    answered, MISSION_ACK; MISSION_REQUEST_LIST, MISSION_COUNT, each item requested in turn;
    the final MISSION_ACK and the comparison. Lost datagrams are resent every ``every`` s."""

    def __init__(self, link: Link, items: Sequence[dict[str, Any]], every: float,
                 window: int, timeout: float | None = None,
                 guard: Callable[[], str | None] | None = None) -> None:
        self.link, self.items, self.every, self.window = link, items, every, max(1, window)
        self.guard = guard
        self.timeout = link.timeout if timeout is None else timeout
        self.state = "upload"
        self.sent = -1  # the last item sent (upload), or requested (read-back)
        self.got: dict[int, Any] = {}  # items read back, by seq
        self.asked: set[int] = set()  # read-back requests outstanding
        self.back: list[Any] = []
        self.count = 0
        self.error: LinkError | None = None
        self.step_deadline = link.clock.now() + self.timeout
        self.again = time.monotonic() + every
        link.pump()
        link.conn.mav.mission_count_send(link.target, 1, len(items))

    @property
    def done(self) -> bool:
        return self.state in ("ok", "failed")

    def _fail(self, why: str) -> None:
        self.state, self.error = "failed", LinkError(f"drone {self.link.drone + 1}: {why}")

    def _progress(self) -> None:
        self.step_deadline = self.link.clock.now() + self.timeout
        self.again = time.monotonic() + self.every

    def _request_window(self, again: bool = False) -> None:
        """Ask for the next items not yet read back, up to ``window`` outstanding (each
        MISSION_REQUEST_INT is answered on its own, so they may travel together); ``again``:
        ask once more for those outstanding (a datagram may be lost)."""
        if again:
            self.asked = {q for q in self.asked if q not in self.got}
            for q in sorted(self.asked):
                self.link.conn.mav.mission_request_int_send(self.link.target, 1, q)
        self.asked -= set(self.got)
        q = self.sent + 1
        while len(self.asked) < self.window and q < self.count:
            if q not in self.got:
                self.link.conn.mav.mission_request_int_send(self.link.target, 1, q)
                self.asked.add(q)
            self.sent = q
            q += 1

    def on(self, t: float, msg: Any) -> None:
        k = msg.get_type()
        mav, target = self.link.conn.mav, self.link.target
        if self.state == "upload":
            if k in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and 0 <= msg.seq < len(self.items):
                why = self.guard() if self.guard is not None \
                    and msg.seq == len(self.items) - 1 else None
                if why is not None:  # the last item makes the vehicle take the mission
                    self._fail(f"upload withheld before its last item: {why}")
                    return
                self.sent = int(msg.seq)
                mav.mission_item_int_send(target, 1, **self.items[msg.seq])
                self._progress()
            elif k == "MISSION_ACK":
                if msg.type != ML.MAV_MISSION_ACCEPTED:
                    name = ML.enums["MAV_MISSION_RESULT"][msg.type].name \
                        if msg.type in ML.enums["MAV_MISSION_RESULT"] else str(msg.type)
                    self._fail(f"upload refused ({name})")
                    return
                self.link.reply_time = t
                self.state, self.sent = "list", -1
                self._progress()
                mav.mission_request_list_send(target, 1)
        elif self.state == "list" and k == "MISSION_COUNT":
            self.count = int(msg.count)
            self.state = "items"
            self._progress()
            if self.count:
                self._request_window()
            else:
                self._finish()
        elif self.state == "items" and k == "MISSION_ITEM_INT" \
                and 0 <= msg.seq < self.count and msg.seq not in self.got:
            self.got[int(msg.seq)] = msg
            self._progress()
            if len(self.got) < self.count:
                self._request_window()
            else:
                self.back = [self.got[q] for q in range(self.count)]
                self._finish()

    def _finish(self) -> None:
        self.link.conn.mav.mission_ack_send(self.link.target, 1, ML.MAV_MISSION_ACCEPTED)
        if len(self.back) != len(self.items):
            self._fail(f"read back {len(self.back)} items, sent {len(self.items)}")
            return
        for a, b in zip(self.items, self.back, strict=True):
            diff = _same(a, b)
            if diff is not None and a["seq"] != 0:  # the vehicle rewrites home (item 0)
                self._fail(f"item {a['seq']} read back differs ({diff})")
                return
        self.state = "ok"

    def tick(self, now: float) -> None:
        if self.link.clock.now() > self.step_deadline:
            missing = min(set(range(self.count)) - set(self.got), default=0)
            what = {"upload": "MISSION_REQUEST / MISSION_ACK", "list": "MISSION_COUNT",
                    "items": f"MISSION_ITEM_INT {missing}"}[self.state]
            self._fail(f"no {what} within {self.timeout:g} s")
            return
        if now < self.again:
            return
        self.again = now + self.every
        mav, target = self.link.conn.mav, self.link.target
        if self.state == "upload":
            if self.sent < 0:
                mav.mission_count_send(target, 1, len(self.items))
            else:
                mav.mission_item_int_send(target, 1, **self.items[self.sent])
        elif self.state == "list":
            mav.mission_request_list_send(target, 1)
        elif self.state == "items":
            self._request_window(again=True)


def upload_verified_all(jobs: Sequence[tuple[Link, Sequence[dict[str, Any]]]],
                        every: float = 0.5, window: int = READ_WINDOW,
                        timeout: float | None = None,
                        guards: Sequence[Callable[[], str | None] | None] | None = None
                        ) -> list[LinkError | None]:
    """Upload each (link, items) and read it back, all vehicles at once; for each, None when
    its mission was accepted and read back identical, else the LinkError. ``window``: item
    requests of the read-back in flight at once (1: strictly one after another).
    ``timeout``: seconds of the vehicle's time (the links' clock) each step may wait
    (default: each link's), checked only after the messages waiting were read, so that a
    loaded ground station neither waits longer in the vehicle's time nor misses a reply
    that came in time. Every message read meanwhile is queued in its link's ``events``,
    in order. ``guards``: per job, asked before the last item goes (the one that makes the
    vehicle take the mission): a reason not to send it (the transfer then fails, the
    vehicle keeps its mission), or None."""
    gs = list(guards) if guards is not None else [None] * len(jobs)
    tr = [_Transfer(link, items, every, window, timeout, g)
          for (link, items), g in zip(jobs, gs, strict=True)]
    by_link = {id(x.link): x for x in tr}
    links = {id(x.link): x.link for x in tr}
    for lk in list(links.values()):
        links.update({id(o): o for o in lk.others})
    fds = [fd for fd in (getattr(lk.conn, "fd", None) for lk in links.values())
           if isinstance(fd, int) and fd >= 0]
    while not all(x.done for x in tr):
        if fds:
            try:
                select.select(fds, [], [], 0.005)
            except (OSError, ValueError):
                time.sleep(0.001)
        else:
            time.sleep(0.001)
        now = time.monotonic()
        for key, lk in links.items():
            new = lk.pump()
            x = by_link.get(key)
            if x is None or x.done:
                continue
            for t, msg in new:
                x.on(t, msg)
                if x.done:
                    break
            if not x.done:
                x.tick(now)
    return [x.error for x in tr]


def command_all(jobs: Sequence[tuple[Link, int, Sequence[float]]], every: float = 0.3,
                timeout: float | None = None) -> list[int | None]:
    """Send each (link, command, params) at once and wait for every COMMAND_ACK (resent every
    ``every`` wall seconds); for each the MAV_RESULT, None when none came within ``timeout``
    seconds of the vehicle's time (default each link's). Each link's ``reply_time`` is left
    at its acknowledgement's vehicle time when there is one; every message read meanwhile
    is queued in ``events``."""
    out: list[int | None] = [None] * len(jobs)
    when: list[float] = [0.0] * len(jobs)
    tries = [0] * len(jobs)
    for lk, c, p in jobs:
        lk.pump()
        lk.send_command(c, *p)
    start = jobs[0][0].clock.now() if jobs else 0.0
    again = time.monotonic() + every
    links = {id(lk): lk for lk, _, _ in jobs}
    for lk, _, _ in jobs:
        links.update({id(o): o for o in lk.others})
    fds = [fd for fd in (getattr(lk.conn, "fd", None) for lk in links.values())
           if isinstance(fd, int) and fd >= 0]
    while any(r is None for r in out):
        if fds:
            try:
                select.select(fds, [], [], 0.003)
            except (OSError, ValueError):
                time.sleep(0.001)
        for lk in links.values():
            for t, msg in lk.pump():
                if msg.get_type() != "COMMAND_ACK":
                    continue
                for j, (lj, c, _) in enumerate(jobs):
                    if lj is lk and out[j] is None and int(msg.command) == c:
                        out[j], when[j] = int(msg.result), t
                        break
        now = jobs[0][0].clock.now()
        if any(now - start > (lk.timeout if timeout is None else timeout)
               for (lk, _, _), r in zip(jobs, out, strict=True) if r is None):
            break
        if time.monotonic() > again:
            again = time.monotonic() + every
            for j, (lk, c, p) in enumerate(jobs):
                if out[j] is None:
                    tries[j] = min(tries[j] + 1, 255)
                    lk.send_command(c, *p, confirmation=tries[j])
    for j, (lk, _, _) in enumerate(jobs):
        if out[j] is not None:
            lk.reply_time = when[j]
    return out
