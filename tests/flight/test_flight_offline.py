"""Dry run, log files, comparison, checks, mission items, clock: no vehicle needed."""

import math
import socket
import threading

import numpy as np
import pandas as pd
import pytest

from studykit.errors import FlightError, FormatError
from studykit.flight import (
    FlightLog,
    Geofence,
    Link,
    check_limits,
    compare,
    dry_run,
    mission_items,
    read_dry_run,
    read_log,
    replay,
    setpoint_stream,
    write_log,
)
from studykit.flight._mav import PX4_MODES, mavlink, new_encoder
from studykit.flight.clock import VehicleClock
from studykit.flight.log import COLUMNS
from studykit.flight.setpoints import TYPE_MASK_POSITION_YAW
from studykit.flight.replay import transit_rows
from studykit.flight.synthetic import orbit_trajectory
from studykit.model import VehicleLimits


def test_dry_run_writes_every_message(short_plan, tmp_path):
    out = tmp_path / "messages.jsonl"
    result = dry_run(short_plan, out)
    assert result.ok
    msgs = read_dry_run(out)
    names = [m["mavpackettype"] for m in msgs]
    commands = [m["command"] for m in msgs if m["mavpackettype"] == "COMMAND_LONG"]
    # Gimbal probe, GUIDED, arm, take-off, in that order; the end stays in GUIDED (no LOITER).
    assert commands == [mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, mavlink.MAV_CMD_DO_SET_MODE,
                        mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_NAV_TAKEOFF]  # fmt: skip
    modes = [m["param2"] for m in msgs if m.get("command") == mavlink.MAV_CMD_DO_SET_MODE]
    assert modes == [4]  # ArduPilot Copter GUIDED
    takeoff = next(m for m in msgs if m.get("command") == mavlink.MAV_CMD_NAV_TAKEOFF)
    assert takeoff["param7"] == pytest.approx(5.0)  # the plan's first altitude
    setpoints = [m for m in msgs if m["mavpackettype"] == "SET_POSITION_TARGET_LOCAL_NED"]
    # Position, velocity, acceleration, yaw and yaw rate (type_mask 0), then the position-only hold.
    assert {m["type_mask"] for m in setpoints} == {0, TYPE_MASK_POSITION_YAW}
    assert {m["coordinate_frame"] for m in setpoints} == {1}
    assert names.index("SET_POSITION_TARGET_LOCAL_NED") > names.index("COMMAND_LONG") + 3  # after take-off
    # The end: position-only targets at the plan's final position, which GUIDED holds indefinitely.
    hold = [m for m in setpoints if m["type_mask"] == TYPE_MASK_POSITION_YAW]
    assert len(hold) == 3 and setpoints[-1]["type_mask"] == TYPE_MASK_POSITION_YAW
    gimbal = [m for m in msgs if m["mavpackettype"] == "GIMBAL_MANAGER_SET_PITCHYAW"]
    assert len(gimbal) == len(setpoints) - len(hold)
    assert all(m["pitch_rate"] is None and m["yaw_rate"] is None for m in gimbal)
    # Yaw-locked to north: the gimbal's yaw is the plan's camera heading, flags YAW_LOCK | IN_EARTH_FRAME.
    assert {m["flags"] for m in gimbal} == {16 | 64}
    # The plan's setpoints are among them, 50 ms apart, ending at the plan's end.
    stream = setpoint_stream(short_plan, rate_hz=20)
    plan_rows = result.log.rows("setpoint").dropna(subset=["plan_t_s"])
    assert len(plan_rows) == len(stream)
    last = stream.row(len(stream) - 1)
    match = [m for m in setpoints if abs(m["x"] - last["north"]) < 1e-4 and abs(m["y"] - last["east"]) < 1e-4]
    assert match
    assert hold[-1]["x"] == pytest.approx(last["north"], abs=1e-4) and hold[-1]["z"] == pytest.approx(last["down"], abs=1e-4)
    # The hex is the real MAVLink 2 frame: it decodes to the same message.
    decoded = new_encoder(1, 1).parse_buffer(bytes.fromhex(setpoints[10]["mavlink_hex"]))[0]
    assert decoded.get_type() == "SET_POSITION_TARGET_LOCAL_NED" and decoded.x == pytest.approx(setpoints[10]["x"])
    assert bytes.fromhex(setpoints[10]["mavlink_hex"])[0] == 0xFD  # MAVLink 2 start byte


def test_dry_run_px4_streams_before_offboard(short_plan, tmp_path):
    out = tmp_path / "px4.jsonl"
    assert dry_run(short_plan, out, autopilot="px4").ok
    msgs = read_dry_run(out)
    names = [m["mavpackettype"] for m in msgs]
    i_mode = next(i for i, m in enumerate(msgs) if m.get("command") == mavlink.MAV_CMD_DO_SET_MODE)
    assert msgs[i_mode]["param2"] == 6  # PX4 main mode OFFBOARD
    assert names[:i_mode].count("SET_POSITION_TARGET_LOCAL_NED") >= 20  # > 1 s at 20 Hz first
    final = [m for m in msgs if m.get("command") == mavlink.MAV_CMD_DO_SET_MODE][-1]
    assert (int(final["param2"]) << 16 | int(final["param3"]) << 24) == PX4_MODES["AUTO.LOITER"]


def test_geofence_refuses_before_sending(short_plan, tmp_path):
    out = tmp_path / "never.jsonl"
    with pytest.raises(FlightError, match=r"geofence: the plan leaves the fence .*radius 3.0 m"):
        dry_run(short_plan, out, fence=Geofence(radius_m=3.0))
    assert not out.exists()
    with pytest.raises(FlightError, match=r"altitude 5.5 m \(band \[1.0, 5.5\] m\)"):
        dry_run(short_plan, out, fence=Geofence(min_altitude_m=1.0, max_altitude_m=5.5))
    # With a real link the plan is refused before the radio is opened (nothing listens here).
    with pytest.raises(FlightError, match="geofence"):
        replay(short_plan, "udpout:127.0.0.1:9", fence=Geofence(radius_m=3.0))


def test_limits_refuse_a_plan_too_fast_for_the_vehicle(short_plan):
    with pytest.raises(FlightError, match="VehicleLimits.max_speed"):
        check_limits(short_plan, VehicleLimits(max_speed=1.0))
    with pytest.raises(FlightError, match="gimbal_pitch_min"):
        check_limits(short_plan, VehicleLimits(gimbal_pitch_min=math.radians(-20)))
    check_limits(short_plan)


def test_transit_is_rest_to_rest():
    goal = {"north": 10.0, "east": -4.0, "down": -8.0, "yaw": 3.0, "gimbal_pitch": -0.5, "gimbal_yaw": 0.2}
    rows = transit_rows([0.0, 0.0, -5.0], -3.0, (0.0, 0.0), goal, 20.0, 3.0, math.radians(45))
    assert rows[0]["north"] == 0.0 and rows[-1]["north"] == pytest.approx(10.0)
    assert all(abs(rows[k][v]) < 1e-9 for k in (0, -1) for v in ("vn", "ve", "vd", "an"))
    speeds = [math.hypot(r["vn"], r["ve"], r["vd"]) for r in rows]
    assert max(speeds) == pytest.approx(3.0, rel=0.02)
    # Yaw goes the short way from -3.0 to 3.0 rad (through ±pi), not through 0.
    assert all(abs(r["yaw"]) > 2.9 for r in rows)


def _synthetic_log(plan, offset_ned, gimbal_pitch_bias):
    """A log in which the vehicle flew the plan exactly, displaced by ``offset_ned`` and with
    a gimbal pitch bias, sampled at 25 Hz on a vehicle clock starting at 100 s."""
    t0 = 100.0
    tau = np.arange(0, plan.end_time, 0.04)
    s = plan.sample(plan.t[0] + tau)
    stream = setpoint_stream(plan, rate_hz=25)
    ned = np.asarray(stream.position) + offset_ned
    rows = []
    for k, t in enumerate(tau):
        base = {c: math.nan for c in COLUMNS}
        base.update(t_local_s=t, t_vehicle_s=t0 + t, text="")
        rows.append({**base, "kind": "position", "north_m": ned[k, 0], "east_m": ned[k, 1], "down_m": ned[k, 2]})
        rows.append({**base, "kind": "attitude", "yaw_rad": s.quad_yaw[k]})
        rows.append({**base, "kind": "gimbal", "gimbal_pitch_rad": s.gimbal_pitch[k] + gimbal_pitch_bias,
                     "gimbal_yaw_rad": s.gimbal_yaw[k]})  # fmt: skip
    meta = {"home_world_m": stream.home.tolist(), "plan_start_vehicle_s": t0, "status": "completed"}
    return FlightLog(pd.DataFrame(rows, columns=list(COLUMNS)), meta)


def test_compare_reports_known_errors(short_plan):
    log = _synthetic_log(short_plan, offset_ned=np.array([0.3, -0.4, 0.0]), gimbal_pitch_bias=math.radians(2.0))
    c = compare(log, short_plan)
    # Analytic: a constant (0.3, -0.4, 0) m offset has norm 0.5 m; a 2° pitch bias is 2°.
    assert c.value("position_m") == pytest.approx(0.5, abs=1e-6)
    assert c.value("horizontal_m") == pytest.approx(0.5, abs=1e-6)
    assert c.value("vertical_m") == pytest.approx(0.0, abs=1e-6)
    assert c.value("gimbal_pitch_deg") == pytest.approx(2.0, abs=1e-6)
    assert c.value("camera_pitch_deg") == pytest.approx(2.0, abs=1e-6)
    assert c.value("camera_angle_deg") == pytest.approx(2.0, abs=1e-6)  # pure pitch offset, zero roll
    assert c.value("yaw_deg") == pytest.approx(0.0, abs=1e-6)
    assert list(c.table.columns) == ["quantity", "unit", "rms", "max", "n"]
    with pytest.raises(FlightError, match="unknown quantity"):
        c.value("speed")


def test_compare_needs_a_plan_start(short_plan):
    log = _synthetic_log(short_plan, np.zeros(3), 0.0)
    log = FlightLog(log.frame, {**log.meta, "plan_start_vehicle_s": None, "reason": "link lost"})
    with pytest.raises(FlightError, match="nothing to compare"):
        compare(log, short_plan)


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_log_round_trip(short_plan, tmp_path, suffix):
    log = _synthetic_log(short_plan, np.array([0.1, 0.0, 0.0]), 0.0)
    path = write_log(log, tmp_path / f"flight{suffix}")
    back = read_log(path)
    assert back.meta == log.meta
    pd.testing.assert_frame_equal(back.frame[list(COLUMNS)], log.frame[list(COLUMNS)], check_dtype=False)
    assert not list(tmp_path.glob(".*.tmp"))  # atomic: no temporary left behind


def test_bad_log_files_name_the_file(tmp_path):
    bad = tmp_path / "x.csv"
    bad.write_text("kind,t_local_s\nposition,1\n")
    with pytest.raises(FormatError, match=r"x\.csv: line 1"):
        read_log(bad)
    (tmp_path / "x.txt").write_text("")
    with pytest.raises(FormatError, match="unknown flight log suffix"):
        read_log(tmp_path / "x.txt")
    junk = tmp_path / "j.parquet"
    junk.write_bytes(b"not parquet")
    with pytest.raises(FormatError, match="j.parquet: not a readable Parquet"):
        read_log(junk)


def test_mission_items_follow_the_plan():
    plan = orbit_trajectory(duration_s=20.0, radius_m=10.0)
    home_geo = (47.0, 8.0, 400.0)
    items = mission_items(plan, home_geo, spacing_s=5.0)
    assert [it.seq for it in items] == list(range(len(items)))
    assert items[0].command == mavlink.MAV_CMD_NAV_WAYPOINT and items[0].x == 470000000  # home
    assert items[1].command == mavlink.MAV_CMD_NAV_TAKEOFF
    wps = [it for it in items[2:] if it.command == mavlink.MAV_CMD_NAV_WAYPOINT]
    assert len(wps) == 5  # t = 0, 5, 10, 15, 20 s
    assert all(it.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT for it in wps)
    # The orbit starts 10 m south of its centre, which is 10 m north of home: so at home.
    # pymap3d: 1e-7 deg of latitude is ~1.1 cm here.
    assert wps[0].x == pytest.approx(470000000, abs=2) and wps[0].z == pytest.approx(10.0, abs=1e-3)
    gimbals = [it for it in items if it.command == mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW]
    assert len(gimbals) == 5
    # Every param finite (ArduPilot refuses a whole mission for one NaN); headings as CONDITION_YAW.
    assert all(math.isfinite(v) for it in items for v in (it.param1, it.param2, it.param3, it.param4, it.z))
    yaws = [it for it in items if it.command == mavlink.MAV_CMD_CONDITION_YAW]
    assert len(yaws) == 5 and all(it.param4 == 0.0 for it in wps)
    s = plan.sample(plan.t[0] + np.array([0.0, 5.0, 10.0, 15.0, 20.0]))
    assert [y.param1 for y in yaws] == pytest.approx(list(np.degrees(s.quad_yaw) % 360.0), abs=1e-3)
    with pytest.raises(FlightError, match="home_geodetic"):
        mission_items(plan, (95.0, 8.0, 0.0))


@pytest.mark.parametrize("request_int", [False, True])
def test_mission_upload_answers_either_request(make_sim, request_int):
    from studykit.flight import upload_plan

    sim, connect = make_sim(mission_request_int=request_int)
    plan = orbit_trajectory(duration_s=10.0, radius_m=8.0)
    with Link(connect) as link:
        up = upload_plan(plan, link, spacing_s=2.0, acceptance_radius_m=1.0)
    got = sim.mission
    assert len(got) == len(up.items) == len(up.read_back) > 10
    assert [(m.command, m.x, m.y) for m in got[1:]] == [(m.command, m.x, m.y) for m in up.items[1:]]
    # The read-back names what the autopilot changed: home in item 0, and the acceptance radius it
    # does not store (param 2 of every waypoint but home).
    radius = [c for c in up.changes if "param2 (acceptance radius) sent 1, read back 0" in c]
    n_wp = sum(1 for m in up.items[2:] if m.command == mavlink.MAV_CMD_NAV_WAYPOINT)
    assert len(radius) == n_wp
    assert any(c.startswith("item 0 MAV_CMD_NAV_WAYPOINT: z") for c in up.changes)
    assert len(up.changes) == n_wp + 1


def test_mission_with_nan_is_refused_as_ardupilot_does(make_sim):
    # Issue 13: ArduPilot refused the whole mission for the gimbal items' NaN rates.
    sim, connect = make_sim()
    plan = orbit_trajectory(duration_s=6.0, radius_m=8.0)
    items = mission_items(plan, (47.0, 8.0, 400.0), spacing_s=2.0)
    bad = next(i for i, it in enumerate(items) if it.command == mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW)
    items[bad].param3 = math.nan
    with Link(connect) as link:
        with pytest.raises(FlightError, match="MAV_MISSION_INVALID_PARAM3"):
            link.upload_mission(items)


def test_vehicle_clock_fits_rate_and_offset():
    # A vehicle clock running 4x fast, observed with random positive transport delays.
    rng = np.random.default_rng(1)
    clock = VehicleClock()
    for k in range(400):
        local = 10.0 + k * 0.01
        delay = rng.exponential(0.004)
        clock.observe(local + delay, (local - 10.0) * 4.0 + 7.0)
    assert clock.ready and clock.rate == pytest.approx(4.0, rel=2e-3)
    assert clock.to_local(7.0 + 4.0 * 2.0) == pytest.approx(12.0, abs=0.003)


def test_not_a_vehicle_is_refused():
    # Something that answers with a ground-station heartbeat only.
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.05)
    enc = new_encoder(42, 190)
    stop = threading.Event()

    def serve():
        peer = None
        while not stop.is_set():
            try:
                _, peer = sock.recvfrom(4096)
            except (TimeoutError, OSError):
                pass
            if peer:
                sock.sendto(enc.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(enc), peer)

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    try:
        with pytest.raises(FlightError, match=r"no vehicle heartbeat .* heard only non-vehicles: system 42"):
            Link(f"udpout:127.0.0.1:{sock.getsockname()[1]}", heartbeat_timeout_s=1.5)
    finally:
        stop.set()
        th.join()
        sock.close()


def test_bad_connection_string_is_named():
    with pytest.raises(FlightError, match="cannot open MAVLink connection '/dev/no-such-port'"):
        Link("/dev/no-such-port", heartbeat_timeout_s=0.1)


def test_cli_dry_run(short_plan, tmp_path, capsys):
    import argparse

    from studykit.flight.cli import register

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    out = tmp_path / "m.jsonl"
    args = parser.parse_args(["flight", "dry-run", "demo:line", "--out", str(out), "--log", str(tmp_path / "l.csv")])
    assert args.func(args) == 0
    assert "dry run completed" in capsys.readouterr().out
    assert len(out.read_text().splitlines()) > 100 and read_log(tmp_path / "l.csv").status == "completed"
    with pytest.raises(FlightError, match="unknown demo"):
        args = parser.parse_args(["flight", "dry-run", "demo:spiral", "--out", str(out)])
        args.func(args)


@pytest.mark.slow
def test_cli_dry_run_accepts_a_far_plan_without_fence_arguments(tmp_path, capsys):
    # Issue 17: the demo's plans fly farther than the default 150 m fence; a dry run has no vehicle
    # to protect, so without fence arguments its fence is sized to the plan (and says so).
    import argparse

    from studykit.flight.cli import register
    from studykit.flight.synthetic import line_trajectory
    from studykit.io.trajectory import save_trajectory

    far = line_trajectory(start=(0.0, 5.0, 0.0), end=(220.0, 140.0, 0.0), duration_s=80.0, stage_s=0.5)
    csv_path, _ = save_trajectory(far, tmp_path / "far")
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    out = tmp_path / "m.jsonl"
    args = parser.parse_args(["flight", "dry-run", str(csv_path), "--out", str(out)])
    assert args.func(args) == 0
    assert "fence sized to the plan (radius 230 m, ceiling 150 m)" in capsys.readouterr().err
    args = parser.parse_args(["flight", "dry-run", str(csv_path), "--out", str(out), "--fence-radius", "150"])
    with pytest.raises(FlightError, match="geofence: the plan leaves the fence"):
        args.func(args)


def test_dry_run_px4_abort_goes_to_hold(short_plan, tmp_path):
    out = tmp_path / "px4-abort.jsonl"

    def ctrl_c(tick):
        if tick.phase == "plan" and tick.plan_t >= 1.0:
            raise KeyboardInterrupt

    from studykit.flight.dryrun import DryRunLink

    with DryRunLink(out, autopilot="px4") as link:
        result = replay(short_plan, link, on_tick=ctrl_c)
    assert result.status == "aborted" and result.hold_mode == "AUTO.LOITER"
    modes = [m for m in read_dry_run(out) if m.get("command") == mavlink.MAV_CMD_DO_SET_MODE]
    assert (int(modes[-1]["param2"]) << 16 | int(modes[-1]["param3"]) << 24) == PX4_MODES["AUTO.LOITER"]
