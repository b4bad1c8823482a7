"""The model against the six ArduCopter SITL flights (excerpts in tests/data/flights)."""

from __future__ import annotations

import numpy as np
import pytest

from sprayplan.motion import VehicleParams, flown_hold
from sprayplan.motion.calibrate import calibrate, identifiable, measured_units
from sprayplan.motion.estimate import estimate
from sprayplan.motion.logs import FlightLog, read_log
from sprayplan.motion.missions import read_mission_file

from .flight_cases import DATA, FLIGHTS, WITH_BIN, flight_json, flight_params, write_tlog


def _estimate(name: str, params: VehicleParams | None = None):
    return estimate(read_mission_file(DATA / name / "mission.waypoints"),
                    params if params is not None else flight_params(name))


@pytest.mark.parametrize("name", FLIGHTS)
def test_each_flight_is_within_five_percent_and_its_legs_within_ten(name):
    fj = flight_json(name)
    est = _estimate(name)
    flown = fj["flown_s"]["arm_to_disarm"]
    assert abs(est.total / flown - 1) <= 0.05
    legs = np.array([leg["travel_s"] for leg in fj["legs"]])
    assert len(est.legs) == len(legs)
    assert np.mean(np.abs(np.array(est.legs) - legs) / legs) <= 0.10
    assert est.end_kind == fj["end"]["type"].lower()
    assert abs(est.takeoff - fj["flown_s"]["takeoff_phase"]) < 0.5
    assert abs(est.end - fj["flown_s"]["end_phase"]) < 0.05 * fj["flown_s"]["end_phase"]


def test_the_constant_speed_model_misses_by_more_than_half():
    for name in FLIGHTS:
        fj = flight_json(name)
        paper = fj["planned_distance_m"]["straight_line_3d"] / fj["mission"]["speed_mps"] + sum(
            s["hold_commanded_s"] for s in fj["stops"])
        assert paper < 0.5 * fj["flown_s"]["arm_to_disarm"]


@pytest.mark.parametrize("name", FLIGHTS)
def test_holds_are_the_integers_flown(name):
    fj = flight_json(name)
    est = _estimate(name)
    by_seq = {it.seq: it for it in est.items}
    for s in fj["stops"]:
        assert flown_hold(s["hold_commanded_s"]) == s["hold_stored_s"]
        assert abs(s["hold_flown_s"] - s["hold_stored_s"]) < 0.01
        assert by_seq[s["seq_hold"]].hold == s["hold_stored_s"]
        assert by_seq[s["seq_arrive"]].hold == 0
    rounded = [w for w in est.warnings if "is flown as" in w]
    assert len(rounded) == sum(s["hold_commanded_s"] != s["hold_stored_s"] for s in fj["stops"])


@pytest.mark.parametrize("name", WITH_BIN)
def test_dataflash_excerpt_times_the_legs_as_flight_json(name):
    fj = flight_json(name)
    log = read_log(DATA / name / "flight_excerpt.BIN")
    assert log.disarm - log.arm == pytest.approx(fj["flown_s"]["arm_to_disarm"], abs=1e-3)
    assert log.params["WPNAV_SPEED"] == fj["sitl"]["params"]["WPNAV_SPEED"]
    units = measured_units(log, estimate(log.mission, flight_params(name)))
    legs = [u.measured for u in units if u.kind == "leg"]
    assert legs == pytest.approx([leg["travel_s"] for leg in fj["legs"]], abs=0.01)
    (takeoff,) = [u.measured for u in units if u.kind == "takeoff"]
    (end,) = [u.measured for u in units if u.kind == "end"]
    assert takeoff == pytest.approx(fj["flown_s"]["takeoff_phase"], abs=0.01)
    assert end == pytest.approx(fj["flown_s"]["end_phase"], abs=0.01)


@pytest.mark.parametrize("name", ["sparse_v8_hold0_rtl", "transit_v5_hold2_rtl"])
def test_telemetry_log_is_read_and_timed(tmp_path, name):
    fj = flight_json(name)
    log = read_log(write_tlog(name, tmp_path / "flight.tlog"))
    assert log.mission is not None and len(log.mission.items) == fj["mission"]["n_items"] - 1
    assert log.params["RTL_ALT"] == 1500.0
    units = measured_units(log, estimate(log.mission, flight_params(name)))
    legs = [u.measured for u in units if u.kind == "leg"]
    # MAVLink events are stamped up to 50 ms early (README of the flights)
    assert legs == pytest.approx([leg["travel_s"] for leg in fj["legs"]], abs=0.11)
    cal = calibrate([log], flight_params(name))
    assert "SPRAYPLAN_LAND_DELAY" in cal.fitted
    (_, measured, _, after), = cal.totals
    assert after == pytest.approx(measured, rel=0.01)


def test_calibration_on_one_flight_holds_the_others_within_eight_percent(tmp_path):
    for source in (read_log(DATA / "dense_v3_hold1_rtl" / "flight_excerpt.BIN"),
                   read_log(write_tlog("transit_v5_hold2_rtl", tmp_path / "t.tlog"))):
        cal = calibrate([source], VehicleParams())
        assert cal.fitted
        for name in FLIGHTS:
            p = flight_params(name).replace(**{n: getattr(cal.params, n) for n in cal.fitted})
            flown = flight_json(name)["flown_s"]["arm_to_disarm"]
            assert abs(_estimate(name, p).total / flown - 1) <= 0.08, (source.path, name)


def _synthetic_log(name: str, truth: VehicleParams, logged: bool = True) -> FlightLog:
    """A log whose every item ran exactly as the model with ``truth`` says.

    ``logged``: the log carries the firmware parameters (as a DataFlash log does).
    """
    mf = read_mission_file(DATA / name / "mission.waypoints")
    est = estimate(mf, truth)
    values = {k: v for k, v in truth.to_file_units().items() if not k.startswith("SPRAYPLAN_")}
    log = FlightLog("synthetic-" + name, mf, values if logged else {}, arm=0.0, disarm=est.total)
    for it in est.items:
        log.item_start.setdefault(it.seq, it.start)
        if it.kind == "stop":
            log.item_reached[it.seq] = it.end
    return log


def test_calibration_recovers_known_overheads():
    truth = VehicleParams(SPRAYPLAN_STOP_DELAY=0.2, SPRAYPLAN_TURN_DELAY=0.6, SPRAYPLAN_TKOFF_DELAY=4.5,
                          SPRAYPLAN_TKOFF_SPEED=1.8, SPRAYPLAN_LAND_DELAY=3.1)
    logs = [_synthetic_log(n, truth) for n in FLIGHTS]
    cal = calibrate(logs, VehicleParams())
    assert set(cal.fitted) == {"SPRAYPLAN_STOP_DELAY", "SPRAYPLAN_TURN_DELAY", "SPRAYPLAN_TKOFF_DELAY",
                               "SPRAYPLAN_TKOFF_SPEED", "SPRAYPLAN_LAND_DELAY"}
    for n in cal.fitted:
        assert getattr(cal.params, n) == pytest.approx(getattr(truth, n), rel=1e-3, abs=1e-3), n
    assert np.abs(cal.after - np.array([u.measured for u in cal.units])).max() < 1e-3


def test_calibration_fits_only_what_is_asked():
    truth = VehicleParams(WPNAV_ACCEL=1.5, SPRAYPLAN_LAND_DELAY=1.0)
    logs = [_synthetic_log(n, truth, logged=False) for n in ("medium_v5_hold2_land", "sparse_v8_hold0_rtl")]
    # without logged parameters, legs of several lengths identify the acceleration and jerk too
    est = [estimate(lg.mission, VehicleParams()) for lg in logs]
    units = [u for lg, e in zip(logs, est) for u in measured_units(lg, e)]
    assert {"WPNAV_ACCEL", "WPNAV_JERK"} <= set(identifiable(units, logs, est))
    logged = _synthetic_log("medium_v5_hold2_land", truth)
    e = estimate(logged.mission, VehicleParams())
    assert "WPNAV_ACCEL" not in identifiable(measured_units(logged, e), [logged], [e])
    cal = calibrate(logs, VehicleParams(), fit=["WPNAV_ACCEL", "SPRAYPLAN_LAND_DELAY"])
    assert cal.fitted == ("WPNAV_ACCEL", "SPRAYPLAN_LAND_DELAY")
    assert cal.params.WPNAV_ACCEL == pytest.approx(1.5, rel=1e-3)
    assert cal.params.SPRAYPLAN_LAND_DELAY == pytest.approx(1.0, abs=1e-3)
    assert cal.params.WPNAV_JERK == VehicleParams().WPNAV_JERK


def test_unreadable_logs_are_one_clear_error(tmp_path, capfd):
    from sprayplan import InputError

    junk = tmp_path / "junk.BIN"
    junk.write_bytes(bytes(range(256)) * 8)
    with pytest.raises(InputError, match="not a readable flight log"):
        read_log(junk)
    assert "bad header" not in capfd.readouterr().err  # pymavlink's per-byte noise is caught
    other = tmp_path / "mission.plan"
    other.write_text("{}")
    with pytest.raises(InputError, match="not a flight log"):
        read_log(other)
