"""A background loop that flies one emulated vehicle on its own simulated clock.

For tests, benches and manual use with MAVSDK/QGroundControl: each iteration advances the
simulated time by dt_s, steps the endpoint (MAVLink in and out) and then the vehicle, and
sleeps dt_s / speedup of wall time. Simulated time is the only time the autopilot sees.
"""

from __future__ import annotations

import threading
import time

from sim.autopilot.udp import Px4UdpEndpoint
from sim.autopilot.vehicle import Vehicle


class AutopilotRunner:
    def __init__(
        self,
        endpoint: Px4UdpEndpoint,
        vehicle: Vehicle,
        *,
        dt_s: float = 0.02,
        speedup: float = 1.0,
    ) -> None:
        self.endpoint, self.vehicle = endpoint, vehicle
        self.dt_s, self.speedup = dt_s, speedup
        self.sim_time_s = 0.0
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="autopilot", daemon=True)

    def start(self) -> AutopilotRunner:
        self._thread.start()
        return self

    def step_once(self) -> None:
        """One simulated step (also usable with the thread not started: a manual clock)."""
        with self.lock:
            self.sim_time_s += self.dt_s
            setpoint = self.endpoint.step(self.sim_time_s, self.vehicle.state())
            self.vehicle.step(self.dt_s, setpoint)

    def _run(self) -> None:
        while not self._stop.is_set():
            self.step_once()
            time.sleep(self.dt_s / self.speedup)

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def __enter__(self) -> AutopilotRunner:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
        self.endpoint.close()
