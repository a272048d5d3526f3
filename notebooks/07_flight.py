# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 7. Flight
#
# A chosen plan is flown over MAVLink (`studykit.flight.replay`). The same code flies any
# autopilot that speaks MAVLink — ArduPilot Copter or PX4, simulated (SITL) or real — and, by
# default, studykit's built-in simulated vehicle (`SimVehicle`: ArduPilot Copter's MAVLink with
# its default parameters, on loopback UDP). To fly another one, set `CONNECT` to its pymavlink
# connection string:
#
# | vehicle | `CONNECT` |
# |---|---|
# | built-in simulator | `None` (default) |
# | ArduPilot SITL, straight | `"tcp:127.0.0.1:5760"` |
# | ArduPilot SITL behind MAVProxy, or a GCS-style UDP link | `"udpin:0.0.0.0:14550"` |
# | PX4 SITL (offboard port) | `"udpin:0.0.0.0:14540"` |
# | a real vehicle on a telemetry radio / USB | `"/dev/ttyUSB0,57600"`, `"/dev/ttyACM0"` |
#
# (`docs/flight.md` has the commands that start SITL and the checklist for a real vehicle.)
# Whatever it is, the replay first reads the vehicle's own limits from its parameters
# (ArduPilot `WPNAV_*`, `ANGLE_MAX`, `MNT1_*`; PX4 `MPC_*`) and fits the plan to them
# (`retime="scale"`: slower along the same path), sets the autopilot's guard for a silent
# companion, asks for the telemetry it needs, checks the gimbal, and ends holding position and
# altitude without a pilot. The flown trajectory is then compared with the plan, using the
# camera attitude the vehicle *achieved*.
#
# The tracking numbers come from a simulation running in real time (sped up by `SPEEDUP`), so
# unlike the plans they differ a little from run to run.

# %% tags=["parameters"]
SMALL = False  # True: the tiny parameter set of the tests (faster simulation, 160x90 video)
OUT_DIR = "study-output"
SHOT = None  # shot id to fly; None: the first planned shot
METHOD = "ours"
CONNECT = None  # None: the built-in simulated vehicle; else a pymavlink connection string (see above)
SPEEDUP = None  # simulated seconds per real second (built-in simulator only); None: 4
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

# More than 4x starves an in-process simulator on a small, busy machine.
SPEEDUP = SPEEDUP or 4.0
RESOLUTION, FPS = ((160, 90), 5) if SMALL else ((320, 180), 15)
out = StudyOutput(root, "07-flight", "7. Flight")
plans = workflow.load_plans(root / "plans")
fence = flight.Geofence(radius_m=FENCE_RADIUS_M, max_altitude_m=FENCE_MAX_ALTITUDE_M)
candidates = plans[(plans["method"] == METHOD) & (plans["shot_id"] == SHOT if SHOT else True)]
row = None
for r in candidates.itertuples():  # the first plan inside the fence (limits: the vehicle's, below)
    try:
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
dry = flight.dry_run(plan, out.path("flight", "dry-run.jsonl"), fence=fence, rate_hz=RATE_HZ, retime="scale")
messages = flight.read_dry_run(root / "flight" / "dry-run.jsonl")
print(dry.message, "-", len(messages), "messages")

# %% [markdown]
# ## The vehicle
# Connect, read what it is and what it will fly. With `CONNECT = None` the vehicle is the
# built-in simulator; any other connection string reaches a real autopilot the same way.

# %%
sim = None
if CONNECT is None:
    sim = flight.SimVehicle("udpin:127.0.0.1:0", speedup=SPEEDUP, wind_ned_m_s=tuple(WIND_NED_M_S), seed=SEED).start()
    connect = f"udpout:127.0.0.1:{sim.address[1]}"
else:
    connect = CONNECT
link = flight.Link(connect)
envelope = flight.read_envelope(link)
print(f"{link.vehicle.autopilot.name} ({link.vehicle.type_name}) on {connect}")
for name, source in sorted(envelope.sources.items()):
    print(f"  {name:28s} from {source}")
peaks = [p for p in flight.limit_peaks(plan, envelope=envelope) if p.power > 0 and p.bound > 0]
for p in sorted(peaks, key=lambda p: -p.value / p.bound)[:3]:
    print(f"  plan peak {p.quantity}: {p.value:.2f} {p.unit} at t = {p.time_s:.1f} s ({100 * p.value / p.bound:.0f} % of {p.source})")

# %% [markdown]
# ## The flight
# `retime="scale"` slows a plan beyond the vehicle's limits down along its path (without it
# the replay refuses such a plan, naming the parameter, the planned value and the time).

# %%
try:
    result = flight.replay(plan, link, log_path=out.path("flight", "flight.parquet"), fence=fence,
                           rate_hz=RATE_HZ, retime="scale", progress=True)
finally:
    link.close()
    if sim is not None:
        sim.stop()
for line in result.preflight.lines():
    print("pre-flight:", line)
out.note(result.message)
print(result.message)
plan = result.plan  # what was flown: the plan, retimed if it had to be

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
