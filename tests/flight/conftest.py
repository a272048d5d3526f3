import pytest

from studykit.flight.sim import SimVehicle
from studykit.flight.synthetic import line_trajectory


@pytest.fixture
def make_sim():
    """Start simulated vehicles listening on free loopback ports (port 0); yields a factory
    returning ``(sim, connection string for the client)``. Fast by default: 5x real time (more
    starves the in-process simulator on a loaded 2-core machine) and
    a 0.5 s position-estimate delay."""
    sims = []

    def make(**overrides):
        overrides.setdefault("speedup", 5.0)
        overrides.setdefault("estimate_delay_s", 0.5)
        sim = SimVehicle("udpin:127.0.0.1:0", **overrides).start()
        sims.append(sim)
        return sim, f"udpout:127.0.0.1:{sim.address[1]}"

    yield make
    for sim in sims:
        sim.stop()


@pytest.fixture(scope="session")
def short_plan():
    """A 5 s rest-to-rest move of 6 m north, 2 m east, 1 m up while yawing and pitching: within the
    simulated ArduPilot's default limits (peak acceleration 1.8 m/s², WPNAV_ACCEL allows 2.25)."""
    return line_trajectory(start=(0.0, 5.0, 0.0), end=(6.0, 6.0, 2.0), duration_s=5.0,
                           yaw_deg=(0.0, 30.0), gimbal_pitch_deg=(-10.0, -25.0), gimbal_yaw_deg=(0.0, 8.0))
