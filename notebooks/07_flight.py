# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 7. Flight
#
# A chosen plan is flown over MAVLink (`studykit.flight.replay`): pre-flight checks (vehicle
# limits, geofence), take-off, transit to the first keyframe, then position, velocity and
# acceleration setpoints with yaw and gimbal commands at a fixed rate on the vehicle's clock, and
# a hold at the end. Here the vehicle is studykit's built-in simulated one (`SimVehicle`, an
# ArduPilot-like quadrotor on loopback UDP); set `CONNECT` to fly a real one (`udpin:0.0.0.0:14550`,
# `tcp:...`, a serial port). The flown trajectory is then compared with the plan.
#
# The tracking numbers come from a simulation running in real time (sped up by `SPEEDUP`), so
# unlike the plans they differ a little from run to run.

# %% tags=["parameters"]
SMALL = False  # True: the tiny parameter set of the tests (faster simulation, 160x90 video)
OUT_DIR = "study-output"
SHOT = None  # shot id to fly; None: the first planned shot
METHOD = "ours"
CONNECT = None  # None: the built-in simulated vehicle; else a pymavlink connection string
SPEEDUP = None  # simulated seconds per real second; None: 4 (8 when SMALL)
WIND_NED_M_S = [0.0, 0.0, 0.0]  # steady wind of the simulated vehicle, north/east/down
FENCE_RADIUS_M = 800.0  # geofence about home; the virtual city's shots fly far and high
FENCE_MAX_ALTITUDE_M = 300.0
RATE_HZ = 20.0
SEED = 0

# %%
from IPython.display import display

from studykit.pipeline.demo import locate
from studykit.pipeline.notebook import setup, video
from studykit.pipeline.report import StudyOutput

root = setup(OUT_DIR)  # figures inline as PNG, no third-party banners
from studykit import flight
from studykit.pipeline import workflow
from studykit.errors import FlightError
from studykit.flight.setpoints import default_home

SPEEDUP = SPEEDUP or (8.0 if SMALL else 4.0)
RESOLUTION, FPS = ((160, 90), 5) if SMALL else ((320, 180), 15)
out = StudyOutput(root, "07-flight", "7. Flight")
plans = workflow.load_plans(root / "plans")
fence = flight.Geofence(radius_m=FENCE_RADIUS_M, max_altitude_m=FENCE_MAX_ALTITUDE_M)
candidates = plans[(plans["method"] == METHOD) & (plans["shot_id"] == SHOT if SHOT else True)]
row = None
for r in candidates.itertuples():  # the first plan that passes the pre-flight checks
    try:
        flight.check_limits(r.trajectory)
        flight.check_geofence(r.trajectory, default_home(r.trajectory), fence)
    except FlightError as exc:
        out.note(f"{r.shot_id}/{METHOD} not flown: {exc}")
        if SHOT:
            raise
        continue
    row = r
    break
if row is None:
    raise FlightError(f"no {METHOD} plan passes the pre-flight checks; see the notes above")
shot_id, plan = row.shot_id, row.trajectory
print(f"{shot_id} / {METHOD}: {plan.end_time:.1f} s")

# %% [markdown]
# ## Dry run
# Every message the replay would send, written to a file without a vehicle.

# %%
dry = flight.dry_run(plan, out.path("flight", "dry-run.jsonl"), fence=fence, rate_hz=RATE_HZ)
messages = flight.read_dry_run(root / "flight" / "dry-run.jsonl")
print(dry.message, "-", len(messages), "messages")

# %% [markdown]
# ## The flight

# %%
sim = None
if CONNECT is None:
    sim = flight.SimVehicle("udpin:127.0.0.1:0", speedup=SPEEDUP, wind_ned_m_s=tuple(WIND_NED_M_S), seed=SEED).start()
    connect = f"udpout:127.0.0.1:{sim.address[1]}"
else:
    connect = CONNECT
try:
    result = flight.replay(plan, connect, log_path=out.path("flight", "flight.parquet"), fence=fence,
                           rate_hz=RATE_HZ, progress=True)
finally:
    if sim is not None:
        sim.stop()
out.note(result.message)
print(result.message)

# %% [markdown]
# ## Flown against planned

# %%
comparison = flight.compare(result.log, plan)
out.table(comparison.table, "tracking", "Tracking errors of the flight (real-time simulation: varies run to run)")
fig = comparison.figure()
out.figure(fig, "flown-vs-planned", f"Flown vs planned ({shot_id}, {METHOD})")
display(comparison.table, fig)

# %%
scene = workflow.load_scenes([row.scene])[row.scene]
clip = flight.render_flown(comparison, scene, out.path("flight", "planned-vs-flown.mp4"), fps=FPS, resolution=RESOLUTION)
out.media(clip, "planned-vs-flown", "The planned (left) and the flown (right) video")
video(clip, width=2 * RESOLUTION[0])
