"""Every way a replay ends holds position and altitude without a pilot (issue 13), on the
simulated vehicle whose LOITER follows the throttle stick down as ArduPilot's does.

Each test flies, triggers one end or abort path, then lets the simulated vehicle fly on for
10 s of its time and reads its *true* position (``SimVehicle.history``): altitude within
0.5 m and horizontal position within 1 m of where the hold began (the issue's targets).
"""

import time

import numpy as np
import pytest

from studykit.errors import FlightError
from studykit.flight import Link, compare, replay
from studykit.flight.checks import check_limits
from studykit.flight.synthetic import line_trajectory

pytestmark = [pytest.mark.timeout(120), pytest.mark.slow]

SPEEDUP = 2.0  # spare the CPU: a starved in-process simulator falls behind
# Where a test is about something else than tracking (see test_flight_replay.LOOSE).
LOOSE = 25.0


def _hold_after(sim, seconds: float = 10.0):
    """(altitude drift, horizontal drift) m of the true position over the next ``seconds``
    of simulated time, from now."""
    t0 = sim.sim_time
    deadline = time.monotonic() + 4 * seconds / SPEEDUP + 5.0
    while sim.sim_time < t0 + seconds + 0.1:
        if time.monotonic() > deadline:
            raise AssertionError("the simulated vehicle did not advance 10 s")
        time.sleep(0.05)
    h = sim.history()
    w = h[(h["t_vehicle_s"] >= t0) & (h["t_vehicle_s"] <= t0 + seconds)]
    assert w["t_vehicle_s"].iloc[-1] - w["t_vehicle_s"].iloc[0] >= seconds - 0.1
    ned = w[["north_m", "east_m", "down_m"]].to_numpy()
    dz = float(np.max(np.abs(ned[:, 2] - ned[0, 2])))
    dxy = float(np.max(np.hypot(ned[:, 0] - ned[0, 0], ned[:, 1] - ned[0, 1])))
    return dz, dxy, w


def _assert_holds(sim):
    dz, dxy, w = _hold_after(sim)
    assert dz <= 0.5 and dxy <= 1.0, f"drifted {dz:.2f} m in altitude, {dxy:.2f} m horizontally in 10 s"
    assert -w["down_m"].iloc[-1] > 3.0  # still in the air, not landed
    return dz, dxy


def test_end_holds_where_loiter_would_descend(make_sim, short_plan):
    sim, connect = make_sim(speedup=SPEEDUP)
    result = replay(short_plan, connect, hold_s=0.5, max_tracking_error_m=LOOSE)
    assert result.ok, result.message
    assert result.hold_mode == "GUIDED hold" and sim.mode == "GUIDED"
    _assert_holds(sim)
    # What the old end did: LOITER with the throttle stick at rest descends (SITL: 2.5 m/s).
    alt = -sim.true_position_ned[2]
    sim.set_mode("LOITER")
    time.sleep(1.0 / SPEEDUP + 0.1)
    assert alt - (-sim.true_position_ned[2]) > 1.5


def test_end_in_loiter_when_a_pilot_is_on_the_sticks(make_sim, short_plan):
    sim, connect = make_sim(speedup=SPEEDUP, pilot_on_sticks=True)
    result = replay(short_plan, connect, hold_s=0.5, pilot_on_sticks=True, max_tracking_error_m=LOOSE)
    assert result.ok and result.hold_mode == "LOITER" and sim.mode == "LOITER"
    _assert_holds(sim)  # mid stick: LOITER holds


def test_ctrl_c_abort_holds(make_sim, short_plan):
    sim, connect = make_sim(speedup=SPEEDUP)

    def ctrl_c(tick):
        if tick.phase == "plan" and tick.plan_t >= 1.5:
            raise KeyboardInterrupt

    result = replay(short_plan, connect, on_tick=ctrl_c, max_tracking_error_m=LOOSE)
    assert "Ctrl-C" in result.reason and result.hold_mode == "BRAKE, then GUIDED hold"
    _assert_holds(sim)


def test_tracking_error_abort_holds(make_sim, short_plan):
    sim, connect = make_sim(speedup=SPEEDUP, params={"WPNAV_SPEED": 100.0})
    result = replay(short_plan, connect, max_tracking_error_m=0.5, read_limits=False)
    assert result.reason.startswith("tracking error") and result.hold_mode == "BRAKE, then GUIDED hold"
    _assert_holds(sim)


def test_link_loss_abort_holds(make_sim, short_plan):
    # The radio is lost both ways for 6 s of the vehicle's time (3 s real): the replay sees
    # no heartbeat, asks for BRAKE blind (lost too), and the vehicle's own GCS failsafe — set up
    # by the replay's guard — brakes. When the link is back the replay confirms a hold.
    sim, connect = make_sim(speedup=SPEEDUP)
    cut = {}

    def lose_link(tick):
        if tick.phase == "plan" and tick.plan_t >= 1.0 and not cut:
            cut["t"] = sim.sim_time
            sim.cut_link(6.0)

    result = replay(short_plan, connect, on_tick=lose_link, max_tracking_error_m=LOOSE)
    assert result.reason.startswith("link lost")
    assert result.hold_mode == "BRAKE, then GUIDED hold" and sim.mode == "GUIDED"
    h = sim.history()
    modes = h[h["t_vehicle_s"] > cut["t"]]["mode"].tolist()
    assert "BRAKE" in modes[: int(6 * 50)]  # the GCS failsafe braked while the link was down
    events = result.log.rows("event")["text"].tolist()
    assert any("requested without acknowledgement" in e for e in events)
    assert any(e.startswith("the vehicle speaks again") for e in events)
    _assert_holds(sim)


def test_autopilot_freeze_abort_holds(make_sim, short_plan):
    # The autopilot stops for 6 s of its time (3 s real, as a stopped SITL process): the replay
    # sees it silent after 1.5 s, requests BRAKE blind; the requests wait in its socket and take
    # effect when it goes on, and the replay then confirms the hold (issue 13: "no mode commanded").
    sim, connect = make_sim(speedup=SPEEDUP)
    frozen = {}

    def freeze(tick):
        if tick.phase == "plan" and tick.plan_t >= 1.0 and not frozen:
            frozen["t"] = True
            sim.freeze(6.0)

    result = replay(short_plan, connect, on_tick=freeze, max_tracking_error_m=LOOSE)
    assert result.reason.startswith("link lost")
    assert result.hold_mode == "BRAKE, then GUIDED hold" and sim.mode == "GUIDED"
    assert "no mode commanded" not in result.message
    _assert_holds(sim)


def test_companion_freeze_is_caught_by_the_vehicle(make_sim):
    # This process freezes for 2.5 s real (5 s of the vehicle's time): no setpoints, no
    # heartbeats. The guard set GUID_TIMEOUT (the vehicle stops following the last velocity
    # target) and the GCS failsafe (BRAKE): the vehicle stops within a few metres instead of
    # flying on (issue 13: 36.6 m) and holds; the replay, back, says it stalled and leaves the
    # failsafe's BRAKE alone.
    plan = line_trajectory(start=(0.0, 5.0, 0.0), end=(20.0, 5.0, 0.0), duration_s=14.0)
    sim, connect = make_sim(speedup=SPEEDUP)
    at = {}
    with Link(connect) as link:

        def freeze(tick):
            if tick.phase == "plan" and tick.plan_t >= 6.0 and not at:
                at["t"] = sim.sim_time
                at["p"] = sim.true_position_ned
                with link._send_lock:  # the reader's heartbeat waits on it too: all of us stop
                    time.sleep(2.5)

        result = replay(plan, link, on_tick=freeze, max_tracking_error_m=LOOSE)
        guard = result.preflight.guard
        assert guard.ok and guard.now["FS_GCS_ENABLE"] == 7
        assert result.reason.startswith("the companion stalled") and "failsafe took over (BRAKE)" in result.reason
        assert result.hold_mode == "BRAKE (the vehicle's own)" and sim.mode == "BRAKE"
        dz, dxy = _assert_holds(sim)
        # Flown after the freeze: the plan's speed there for GUID_TIMEOUT, then the stop.
        travel = float(np.hypot(*(sim.true_position_ned - at["p"])[:2]))
        v = float(np.max(np.linalg.norm(plan.sample(plan.t[0] + np.array([6.0])).velocity, axis=1)))
        assert travel <= v * guard.now["GUID_TIMEOUT"] + v * v / 2.0 + 1.0
    # The guard's parameters are back as they were.
    assert sim.params["FS_GCS_ENABLE"] == 0 and sim.params["GUID_TIMEOUT"] == 3.0


def _fast_plan():
    # 80 m in 12 s: 11.9 m/s at its peak, 3.3 m/s² — what the planner's default limits (12 m/s,
    # 5 m/s²) let through, give or take the check's 2 % slack.
    return line_trajectory(start=(0.0, 10.0, 0.0), end=(80.0, 10.0, 0.0), duration_s=12.0)


def test_a_plan_beyond_the_vehicle_fails_on_the_sim_as_on_sitl(make_sim):
    plan = _fast_plan()
    sim, connect = make_sim(speedup=SPEEDUP)
    # Refused before arming, naming the parameter, the planned value and the time.
    with pytest.raises(FlightError, match=r"speed is 1\d\.\d\d m/s at t = \d+\.\d\d s, above 9\.00 m/s allowed by "
                                          r"WPNAV_SPEED = 1000 cm/s"):  # fmt: skip
        replay(plan, connect)
    assert not sim.armed
    # Flown anyway without reading the limits (what the replay did before): GUIDED holds it to
    # WPNAV_SPEED and it falls behind until the tracking check aborts, as on SITL.
    result = replay(plan, connect, read_limits=False, fence=_fence())
    assert result.status == "aborted" and result.reason.startswith("tracking error"), result.message


def test_retime_fits_the_plan_to_the_vehicle(make_sim):
    plan = _fast_plan()
    sim, connect = make_sim(speedup=SPEEDUP)
    result = replay(plan, connect, retime="scale", fence=_fence(), hold_s=0.5)
    assert result.ok, result.message
    assert "slowed down" in result.preflight.retimed and result.plan.end_time > plan.end_time * 1.3
    check_limits(result.plan, envelope=result.preflight.envelope)
    # Flown to the end without falling behind (the tracking targets themselves are the benchmark's:
    # at 9 m/s a loaded machine's timing noise alone is tenths of a metre).
    c = compare(result.log, result.plan)
    assert c.value("position_m", "max") < 3.0


def _fence():
    from studykit.flight import Geofence

    return Geofence(radius_m=150.0)
