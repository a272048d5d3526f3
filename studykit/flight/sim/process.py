"""The simulated vehicle in the foreground (``studykit flight sim``) or in its own process."""

from __future__ import annotations

import time

import numpy as np

from ...errors import FlightError
from .vehicle import SimVehicle

__all__ = ["SimProcess", "run_forever"]


def run_forever(connect: str, **overrides) -> None:
    """Run a :class:`SimVehicle` in the foreground until Ctrl-C (for ``studykit flight sim``)."""
    sim = SimVehicle(connect, **overrides).start()
    try:
        while True:
            time.sleep(0.5)
    finally:
        sim.stop()


def _process_main(overrides: dict, ready, stop, results) -> None:
    sim = SimVehicle("udpin:127.0.0.1:0", **overrides).start()
    ready.put(sim.address[1])
    stop.wait()
    results.put((sim.setpoint_receipts(), sim.history()))
    sim.stop()


class SimProcess:
    """A :class:`SimVehicle` in its own process (its own interpreter lock), listening on a
    free loopback port: ``connect`` is the client's connection string. ``stop()`` ends it
    and returns its setpoint receipts (see :meth:`SimVehicle.setpoint_receipts`); the
    simulated truth (:meth:`SimVehicle.history`) is then :attr:`history`."""

    def __init__(self, **overrides):
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        self._ready, self._results, self._stop = ctx.Queue(), ctx.Queue(), ctx.Event()
        self._proc = ctx.Process(target=_process_main, args=(overrides, self._ready, self._stop, self._results),
                                 daemon=True)  # fmt: skip
        self._proc.start()
        self.history = None
        try:
            port = self._ready.get(timeout=60)
        except Exception:
            self._proc.kill()
            raise FlightError("SimProcess: the simulator process did not start within 60 s") from None
        self.connect = f"udpout:127.0.0.1:{port}"

    def stop(self) -> np.ndarray:
        self._stop.set()
        try:
            receipts, self.history = self._results.get(timeout=20)
        finally:
            self._proc.join(timeout=5)
            if self._proc.is_alive():
                self._proc.kill()
        return receipts
