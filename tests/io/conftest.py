"""Fixtures of the io tests: the real third-party files and small model trajectories."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from studykit import model
from studykit.shot import GeoOrigin, Keyframe, Shot, Trajectory

REAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "real-inputs"
#: the real files whose licences allow shipping them (tests/data/real-inputs/SOURCES.md)
SHIPPED = Path(__file__).resolve().parents[1] / "data" / "real-inputs"
#: why the others are not shipped: the skip reason a clone without shared/ prints (pytest -ra)
NOT_SHIPPED = {
    "google_earth/Touring.Complete_Demo.kml": "Google's kml-samples carry no licence",
    "google_earth/golden-gate.kml": "Google's kml-samples carry no licence",
    "google_earth/sample_tour.kml": "Google's kml-samples carry no licence",
    "google_earth/fiumicino-5.json": "its repository states no licence",
    "google_earth/furuhashi-zoomin-2020.esp": "its repository states no licence",
    "drone_missions/copter_mission.txt": "GPL-3.0, kept out of this MIT repository",
}


@pytest.fixture(scope="session")
def real_inputs() -> Path:
    """The whole shared/real-inputs folder (for the tests about the set itself)."""
    if not REAL.is_dir():
        pytest.skip(f"real input files not found at {REAL} (the shared/ folder beside the repository)")
    return REAL.resolve()


@pytest.fixture(scope="session")
def shipped_inputs() -> tuple[Path, dict[str, str]]:
    """``(folder of the shipped copies, {file not shipped: why})``."""
    return SHIPPED, NOT_SHIPPED


@pytest.fixture(scope="session")
def real_file():
    """``real_file("drone_missions/waypoints.csv")``: the shipped copy, else the one in
    shared/, else a skip that says why the file is not shipped."""

    def get(relative: str) -> Path:
        for folder in (SHIPPED, REAL):
            if (folder / relative).is_file():
                return (folder / relative).resolve()
        why = NOT_SHIPPED.get(relative, "not listed in tests/data/real-inputs/SOURCES.md")
        pytest.skip(f"real input {relative} not shipped ({why}); it is read from {REAL} when that exists")

    return get


ZURICH = GeoOrigin(47.3769, 8.5417, 408.0)


def make_trajectory(seed: int = 0, n: int = 30, dt: float = 0.2, origin: GeoOrigin | None = ZURICH) -> Trajectory:
    """A trajectory of the model integrated from hover with random inputs (snap), small
    enough that the gimbal pitch stays within the default range."""
    rng = np.random.default_rng(seed)
    start = model.hover_state([0.0, 20.0, 0.0], rng.uniform(-math.pi, math.pi), 0.0, rng.uniform(-0.6, -0.2))
    start[6:9] = rng.normal(0.0, 2.0, 3) + np.array([2.0, 0.0, 0.0])  # moving, so the end keyframe is elsewhere
    inputs = rng.normal(0.0, 1.0, (n, model.N_INPUT)) * np.array([0.3, 0.1, 0.3, 0.05, 0.01, 0.02])
    states = [start]
    for u in inputs:
        states.append(model.step(states[-1], u, dt))
    states = np.array(states)
    t = np.arange(n + 1) * dt
    shot = Shot(
        keyframes=(
            Keyframe(states[0, :3], states[0, 3] + states[0, 4], states[0, 5]),
            Keyframe(states[-1, :3], states[-1, 3] + states[-1, 4], float(np.clip(states[-1, 5], -1.5, 0.5))),
        ),
        origin=origin,
        shot_id=f"random-{seed}",
    )
    theta_in = rng.uniform(0.0, 1.0, n)
    theta, rate = [0.0], [0.0]
    for v in theta_in:
        theta.append(theta[-1] + rate[-1] * dt + v * dt**2 / 2)
        rate.append(rate[-1] + v * dt)
    return Trajectory(
        t=t, states=states, inputs=inputs, theta=np.array(theta), theta_rate=np.array(rate),
        progress_input=theta_in, method="ang", shot=shot,
        stats={"solver": "integrated", "success": True, "iterations": int(seed), "solve_time_s": 0.0},
    )


@pytest.fixture
def trajectory() -> Trajectory:
    return make_trajectory(0)


@pytest.fixture(scope="session")
def make_traj():
    """The :func:`make_trajectory` factory (tests/io has no package to import it from)."""
    return make_trajectory
