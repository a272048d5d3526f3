"""Replays against the simulated vehicle on loopback (in-process, 5x real time)."""

import math
import time

import numpy as np
import pytest

from studykit.errors import FlightError
from studykit.flight import CommandRejected, Link, compare, read_log, replay
from studykit.flight._mav import mavlink
from studykit.flight.compare import flown_trajectory
from studykit.flight.synthetic import line_trajectory

pytestmark = pytest.mark.timeout(120)

# Where a test is about something else than tracking: a starved simulator on a loaded machine
# (load 20 on 2 cores was seen) may fall metres behind; that is not what these tests check.
LOOSE = 25.0


@pytest.mark.slow
def test_full_replay_tracks_the_plan(make_sim, short_plan, tmp_path):
    sim, connect = make_sim(speedup=2.0)  # its tracking numbers are the point: spare the CPU
    result = replay(short_plan, connect, log_path=tmp_path / "flight.parquet", hold_s=0.5)
    assert result.ok, result.message
    # The end holds without a pilot: GUIDED with a position-only target (not LOITER, which follows
    # the throttle stick down).
    assert result.hold_mode == "GUIDED hold" and sim.mode == "GUIDED"
    assert result.gimbal_protocol == "v2"
    log = read_log(tmp_path / "flight.parquet")
    assert log.meta["status"] == "completed"
    assert log.meta["clock_rate"] == pytest.approx(2.0, rel=0.05)  # scheduled on the vehicle's clock
    sp = log.rows("setpoint")
    plan_sp = sp[sp["plan_t_s"].notna()]
    assert len(plan_sp) + log.meta["skipped_setpoints"] == 5 * 20 + 1
    # Setpoints are 50 ms apart on the vehicle's clock even though 2x faster in real time.
    assert np.median(np.diff(plan_sp["t_vehicle_s"])) == pytest.approx(0.05, abs=1e-6)
    # (A loaded test machine slows the simulator below its 2x at times: the tolerance is wide.)
    assert np.median(np.diff(plan_sp["t_local_s"])) == pytest.approx(0.05 / 2, rel=0.25)
    c = compare(log, short_plan)
    assert c.value("position_m") < 0.3
    assert c.value("camera_angle_deg") < 2.0
    assert c.table.set_index("quantity").loc["gimbal_pitch_deg", "n"] > 50
    fig_path = c.save_figure(tmp_path / "cmp.png")
    assert fig_path.stat().st_size > 10_000
    flown = flown_trajectory(log, short_plan)
    assert flown.t[0] < 0.05 and flown.t[-1] > 4.95  # telemetry covers the whole plan
    frames = flown.resample(10.0)
    assert len(frames) == math.floor(flown.end_time * 10 + 1e-9) + 1
    assert np.all(np.isfinite(frames.camera_pitch)) and np.all(np.isfinite(frames.position))


@pytest.mark.slow
def test_link_loss_is_detected_within_1_5_s(make_sim):
    # 24 s of plan at 5x real time: 4.8 s of real streaming, longer than the 1.5 s limit.
    plan = line_trajectory(start=(0.0, 5.0, 0.0), end=(20.0, 6.0, 5.0), duration_s=24.0)
    sim, connect = make_sim()
    stopped = {}

    def kill_vehicle(tick):
        if tick.phase == "plan" and tick.plan_t >= 1.0 and not stopped:
            sim.stop()
            stopped["t"] = time.monotonic()

    result = replay(plan, connect, on_tick=kill_vehicle, link_recovery_s=0.3, max_tracking_error_m=LOOSE)
    detected = time.monotonic() - stopped["t"] - 0.3  # the replay waited 0.3 s for the vehicle to come back
    assert result.status == "aborted" and result.reason.startswith("link lost")
    # Detected when the heartbeat is 1.5 s old: the last one came at most one simulated second
    # (0.2 s real) before the stop. The slack covers a stalled test machine.
    age = float(result.reason.split("no heartbeat for ")[1].split(" s")[0])
    assert 1.5 <= age <= 1.6
    assert detected <= 1.5 + 0.4
    events = result.log.rows("event")["text"].tolist()
    assert any("requested without acknowledgement" in e for e in events)
    assert result.hold_mode.startswith("BRAKE requested blind, unconfirmed")
    after = result.log.rows("setpoint")
    assert after["plan_t_s"].max() < 1.0 + 5 * 1.7  # streaming stopped at detection


def test_ctrl_c_aborts_to_brake_and_stops_streaming(make_sim, short_plan):
    sim, connect = make_sim()

    def ctrl_c(tick):
        if tick.phase == "plan" and tick.plan_t >= 0.5:
            raise KeyboardInterrupt

    result = replay(short_plan, connect, on_tick=ctrl_c, max_tracking_error_m=LOOSE)
    assert result.status == "aborted" and "Ctrl-C" in result.reason
    assert result.hold_mode == "BRAKE, then GUIDED hold" and sim.mode == "GUIDED"
    events = result.log.rows("event")["text"].tolist()
    assert events.index("mode BRAKE set (abort)") < next(i for i, e in enumerate(events) if e.startswith("GUIDED hold where"))
    n = len(sim.setpoint_receipts())
    time.sleep(0.3)
    assert len(sim.setpoint_receipts()) == n  # nobody streams any more


def test_pilot_override_stops_streaming_without_commanding(make_sim, short_plan):
    sim, connect = make_sim()

    def rc_switch(tick):
        if tick.phase == "plan" and tick.plan_t >= 0.5:
            sim.set_mode("LOITER")

    result = replay(short_plan, connect, on_tick=rc_switch, max_tracking_error_m=LOOSE)
    assert result.status == "aborted" and "left GUIDED (now LOITER)" in result.reason
    assert result.hold_mode == "LOITER (the vehicle's own)" and sim.mode == "LOITER"


def test_tracking_error_aborts(make_sim, short_plan):
    # A vehicle that GUIDED limits to 1 m/s (WPNAV_SPEED) falls behind a plan at 2.9 m/s; asked not to
    # read its limits, the replay flies it and aborts on the tracking error.
    sim, connect = make_sim(params={"WPNAV_SPEED": 100.0})
    result = replay(short_plan, connect, max_tracking_error_m=0.5, read_limits=False)
    assert result.status == "aborted" and result.reason.startswith("tracking error")
    assert sim.mode == "GUIDED" and result.hold_mode == "BRAKE, then GUIDED hold"


def test_old_gimbal_falls_back_to_do_mount_control(make_sim, short_plan):
    sim, connect = make_sim(gimbal="mount")
    result = replay(short_plan, connect, hold_s=0.2, max_tracking_error_m=LOOSE)
    assert result.ok and result.gimbal_protocol == "mount"
    gimbal = result.log.rows("gimbal")  # from MOUNT_STATUS
    assert len(gimbal) > 20
    final_pitch = math.degrees(gimbal["gimbal_pitch_rad"].iloc[-1])
    assert final_pitch == pytest.approx(-25.0, abs=1.0)


def test_command_ack_failure_names_the_result(make_sim, short_plan):
    sim, connect = make_sim(command_results={mavlink.MAV_CMD_NAV_TAKEOFF: mavlink.MAV_RESULT_DENIED})
    with pytest.raises(CommandRejected, match="takeoff refused: MAV_RESULT_DENIED") as info:
        replay(short_plan, connect)
    assert info.value.result_name == "MAV_RESULT_DENIED"
    time.sleep(0.2)
    assert not sim.armed  # armed on the ground and going nowhere: disarmed again


def test_arming_refusal_reports_the_autopilot_text(make_sim):
    sim, connect = make_sim(estimate_delay_s=1e6)
    with Link(connect) as link:
        with pytest.raises(FlightError, match="PreArm: Need Position Estimate"):
            link.arm(timeout=0.3, retry_s=0.1)
        with pytest.raises(CommandRejected, match="GUIDED requires position"):
            link.set_mode("GUIDED")


def test_arming_is_retried_until_the_estimate_is_ready(make_sim):
    sim, connect = make_sim(speedup=1.0, estimate_delay_s=1.5)
    with Link(connect) as link:
        link.arm(timeout=5.0, retry_s=0.2)
        assert link.armed and sim.armed
        # It was refused first (the estimate was not ready), then accepted on a retry.
        assert "PreArm: Need Position Estimate" in link.status_texts()
        assert "Arming motors" in link.status_texts()


def test_no_position_estimate_is_a_preflight_error(make_sim, short_plan):
    sim, connect = make_sim(estimate_delay_s=1e6)
    with pytest.raises(FlightError, match="position estimate"):
        replay(short_plan, connect, estimate_timeout_s=0.3)
    assert not sim.armed and not sim.flying
