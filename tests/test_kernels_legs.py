"""The leg-time kernel (_kernels/legs.py) against its numpy twin (motion.model.reference_leg_time
and profile.py): every branch of the S-curve, straight and transit legs, all the parameters."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sprayplan import Mission
from sprayplan import motion as vehicle_motion
from sprayplan._kernels import legs
from sprayplan.fleet import Drone
from sprayplan.heights import HeightModel
from sprayplan.motion import VehicleParams, limits
from sprayplan.motion.model import leg_time, reference_leg_time
from sprayplan.motion.profile import MIN_LENGTH, _corner_table, _interp2, phases

RTOL = 1e-9

params_st = st.builds(
    VehicleParams,
    WPNAV_SPEED=st.floats(0.3, 20.0), WPNAV_ACCEL=st.floats(0.2, 6.0),
    WPNAV_ACCEL_Z=st.floats(0.2, 5.0), WPNAV_ACCEL_C=st.floats(0.0, 10.0),
    WPNAV_JERK=st.floats(0.2, 10.0), WPNAV_SPEED_UP=st.floats(0.2, 6.0),
    WPNAV_SPEED_DN=st.floats(0.2, 6.0), WPNAV_RADIUS=st.floats(0.0, 10.0),
    ATC_INPUT_TC=st.floats(0.01, 1.0), SPRAYPLAN_STOP_DELAY=st.floats(0.0, 3.0),
    SPRAYPLAN_TURN_DELAY=st.floats(0.0, 3.0))
# zero, below MIN_LENGTH, short moves (no full jerk, no cruise), long ones
dist = st.one_of(st.just(0.0), st.floats(0.0, 2 * MIN_LENGTH), st.floats(1e-6, 1.0),
                 st.floats(0.0, 60.0), st.floats(60.0, 600.0))
speed_st = st.one_of(st.none(), st.just(0.0), st.just(-1.0), st.floats(0.3, 20.0))
legs_st = st.lists(st.tuples(dist, dist, dist, st.floats(-20.0, 200.0)), min_size=1, max_size=40)


def agree(fast: np.ndarray, slow: np.ndarray) -> None:
    assert fast.shape == slow.shape
    np.testing.assert_allclose(fast, slow, rtol=RTOL, atol=0.0)
    assert np.array_equal(fast == 0.0, slow == 0.0)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 600.0) | dist, st.floats(0.05, 30.0), st.floats(0.05, 10.0),
       st.floats(0.05, 20.0), st.floats(0.5, 200.0))
@example(0.0, 5.0, 2.0, 1.0, 5.0)
@example(MIN_LENGTH, 5.0, 2.0, 1.0, 5.0)
@example(0.01, 5.0, 2.0, 1.0, 5.0)  # short: no full jerk
@example(3.0, 0.5, 2.0, 1.0, 5.0)  # full jerk, speed-limited
@example(500.0, 10.0, 2.5, 1.0, 5.2)  # cruise
def test_rest_to_rest_is_the_profile_total(length, vmax, amax, jerk, snap):
    slow = float(phases(length, vmax, amax, jerk, snap).total)
    assert legs.rest_to_rest(length, vmax, amax, jerk, snap) == pytest.approx(slow, rel=RTOL,
                                                                              abs=0.0)


def test_both_s_curve_branches_and_the_cruise_are_covered():
    assert legs.MIN_LENGTH == MIN_LENGTH  # one threshold for "no move"
    # the cases the property above samples reach every branch of phases()
    L = np.array([0.01, 3.0, 500.0])
    ph = phases(L, 5.0, 2.0, 1.0, 5.0)
    tj0 = 1.0 * np.pi / 10.0
    assert ph.tj[0] < tj0 and ph.tj[1] == tj0  # short move, then full jerk
    assert ph.t_cruise[1] == 0.0 and ph.t_cruise[2] > 0.0
    for i, x in enumerate(L):
        assert legs.rest_to_rest(float(x), 5.0, 2.0, 1.0, 5.0) == pytest.approx(
            float(ph.total[i]), rel=RTOL)


@settings(max_examples=40, deadline=None)
@given(params_st, speed_st, legs_st, st.booleans())
@example(VehicleParams(), 5.0, [(0.0, 0.0, 0.0, 90.0), (0.0, 4.0, 0.0, 0.0),
                                (0.0, 0.0, 3.0, 0.0), (0.0, 4.0, 3.0, 0.0),
                                (5e-10, 1e-10, 0.0, 0.0), (12.0, 0.0, 0.0, 250.0),
                                (12.0, 3.0, 3.0, -5.0)], True)
@example(VehicleParams(), 5.0, [(0.0, 0.0, 0.0, 90.0), (0.0, 4.0, 0.0, 0.0),
                                (0.0, 0.0, 3.0, 0.0), (0.0, 4.0, 3.0, 0.0),
                                (5e-10, 1e-10, 0.0, 0.0), (12.0, 0.0, 0.0, 250.0),
                                (12.0, 3.0, 3.0, -5.0)], False)
def test_leg_time_kernel_agrees_with_its_numpy_twin(p, speed, rows, straight):
    h, up, dn, turn = (np.array(c) for c in zip(*rows, strict=True))
    for tr in (None, turn):
        agree(leg_time(p, speed, h, up, dn, straight=straight, turn=tr),
              reference_leg_time(p, speed, h, up, dn, straight=straight, turn=tr))


def test_vertical_only_and_degenerate_transit_legs():
    p = VehicleParams()
    h = np.array([0.0, 0.0, 0.0, 0.0, 1e-10, 0.0, 30.0])
    up = np.array([0.0, 6.0, 0.0, 6.0, 6.0, 1e-10, 0.0])
    dn = np.array([0.0, 0.0, 4.0, 4.0, 4.0, 4.0, 0.0])
    for straight in (True, False):
        fast = leg_time(p, 4.0, h, up, dn, straight=straight)
        agree(fast, reference_leg_time(p, 4.0, h, up, dn, straight=straight))
        assert fast[0] == 0.0 and np.all(fast[1:] > 0.0)
    # a climb straight into a descent (no level part) is flown through, and is not free
    rev = leg_time(p, 4.0, 0.0, 6.0, 4.0, straight=False)
    assert rev < leg_time(p, 4.0, 0.0, 6.0, 0.0, straight=False) + leg_time(
        p, 4.0, 0.0, 0.0, 4.0, straight=False)


def test_broadcasting_speeds_and_empty_legs():
    p = VehicleParams(SPRAYPLAN_STOP_DELAY=0.4)
    h = np.linspace(0.0, 80.0, 7)[None, :]
    up = np.array([[0.0], [2.0], [7.0]])
    speeds = np.array([[3.0], [0.0], [6.0]])  # per row, one of them WPNAV_SPEED
    turn = np.linspace(0.0, 180.0, 7)
    for straight in (True, False):
        fast = leg_time(p, speeds, h, up, 1.5, straight=straight, turn=turn)
        assert fast.shape == (3, 7)
        agree(fast, reference_leg_time(p, speeds, h, up, 1.5, straight=straight, turn=turn))
        assert leg_time(p, 5.0, np.zeros((0, 3)), 1.0, 0.0, straight=straight).shape == (0, 3)
        assert np.ndim(leg_time(p, None, 10.0, 1.0, 0.0, straight=straight)) == 0


@settings(max_examples=30, deadline=None)
@given(st.floats(-5.0, 80.0), st.floats(-5.0, 120.0), st.booleans(),
       st.sampled_from([2.0, 5.0, 8.0]))
def test_corner_table_lookup_is_the_profile_interpolation(z, h, up, speed):
    lim = limits(VehicleParams())
    zg, hg, tab = _corner_table(lim, speed, up)
    for zz, hh in ((z, h), (float(zg[3]), float(hg[5])), (float(zg[-1]), float(hg[0]))):
        slow = float(_interp2(zg, hg, tab, np.array(zz), np.array(hh)))
        assert legs.interp2(zg, hg, tab, zz, hh) == pytest.approx(slow, rel=RTOL, abs=1e-15)


@pytest.mark.parametrize("heights", [False, True])
def test_vehicle_time_matrix_is_the_twin_s(monkeypatch, heights):
    rng = np.random.default_rng(5)
    pts = np.column_stack([rng.uniform(-40, 40, (30, 2)), rng.uniform(0, 6, 30)])
    pts[3, :2] = pts[4, :2]  # one vertical-only leg
    m = Mission.build([0, 0, 0], pts, drones=[Drone(motion="vehicle", speed=4.0)],
                      heights=HeightModel() if heights else None)
    fast = np.array(m.time_matrix(0))
    monkeypatch.setattr(vehicle_motion, "leg_time", reference_leg_time)
    slow = m.leg_time(0)
    agree(fast, slow)


def test_warm_up_compiles_what_a_vehicle_matrix_runs():
    from sprayplan import warmup

    warmup._vehicle_legs()
    kernels = (legs.straight_leg_times, legs.transit_leg_times)
    before = [len(k.signatures) for k in kernels]
    assert all(before)
    rng = np.random.default_rng(2)
    pts = np.column_stack([rng.uniform(-20, 20, (12, 2)), rng.uniform(1, 4, 12)])
    m = Mission.build([0, 0, 0], pts, drones=[Drone(motion="vehicle", speed=3.0)] * 2)
    m.time_matrix(0)
    m.replace(heights=HeightModel()).time_matrix(0)
    m.leg_times(0, np.array([1, 2]), np.array([3, 0]))
    assert [len(k.signatures) for k in kernels] == before  # nothing new to compile
