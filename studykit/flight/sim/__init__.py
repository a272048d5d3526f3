"""The built-in simulated vehicle: ArduPilot Copter's MAVLink personality
(:mod:`.vehicle`, :mod:`.missions`, the parameters in :mod:`.config`) over a point-mass
airframe with its autopilot's controllers (:mod:`.physics`); :mod:`.process` runs it in
the foreground or in its own process."""

from .config import ARDUPILOT_PARAMS, SimConfig
from .process import SimProcess, run_forever
from .vehicle import SimVehicle, parse_udp_address

__all__ = ["ARDUPILOT_PARAMS", "SimConfig", "SimProcess", "SimVehicle", "parse_udp_address", "run_forever"]
