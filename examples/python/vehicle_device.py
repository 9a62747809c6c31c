#!/usr/bin/env python3
"""A vehicle driver on the telepass device protocol (docs/hardware.md).

It serves `device/vehicle/{state,command,status}` in a run's namespace:
each cycle it reads the steering, load cell and speed, publishes a
`VehicleStateSample`, takes the slave's `VehicleCommandSample`s and follows
the newest steering and speed setpoints while active; otherwise it holds
the steering where it is and stops. The protocol, lifecycle, validation and
watchdog are `telepass_device.py`'s; this file holds the hardware. Its
"hardware" is a simulated vehicle (`VehicleModel`): a lab replaces the
marked calls with its own I/O and keeps the rest.

Usage (`pip install "iceoryx2==0.10.*"`):

    python3 examples/python/vehicle_device.py --namespace NS [--rate-hz 100]
        [--command-timeout-s 1.0] [--duration-s S] [--prefix P] [--phase-us US]

Prints `ready` once it is inactive on its services, and on SIGTERM/SIGINT
(or after `--duration-s`) one JSON summary line, then exits 0.
"""

import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from telepass_device import (  # noqa: E402
    VEHICLE,
    DeviceLoop,
    VehicleStateSample,
    main,
    mono_ns,
)

STEERING_LOCK_RAD = 0.3


def clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


class VehicleModel:
    """SIMULATED HARDWARE: replace with the lab's I/O.

    Steering servo: first-order lag towards its setpoint (time constant
    0.1 s), rate limited to 1 rad/s, mechanically within +-0.3 rad. Speed:
    first-order towards its setpoint (0.5 s). Tie-rod load cell: 300 lbf/rad
    x angle + 5 lbf s/rad x rate, saturating at +-250 lbf. Integrated over
    the real time between reads.
    """

    SERVO_TAU_S = 0.1
    SERVO_RATE_RAD_S = 1.0
    SPEED_TAU_S = 0.5
    CELL_K_LBF_RAD = 300.0
    CELL_C_LBF_S_RAD = 5.0
    CELL_LIMIT_LBF = 250.0
    MAX_STEP_S = 0.5

    def __init__(self):
        self.x_rad = 0.0
        self.v_rad_s = 0.0
        self.speed_m_s = 0.0
        self.steering_sp_rad = 0.0
        self.speed_sp_m_s = 0.0
        self.last_ns = mono_ns()

    def read(self):
        """(angle, rate, load cell, speed) now."""
        now = mono_ns()
        dt = min(max((now - self.last_ns) / 1e9, 0.0), self.MAX_STEP_S)
        self.last_ns = now
        if dt > 0.0:
            # Exact first-order step, then the rate limit and the lock.
            step = (self.steering_sp_rad - self.x_rad) * (1.0 - math.exp(-dt / self.SERVO_TAU_S))
            step = clamp(step, self.SERVO_RATE_RAD_S * dt)
            x = clamp(self.x_rad + step, STEERING_LOCK_RAD)
            self.v_rad_s = (x - self.x_rad) / dt
            self.x_rad = x
            self.speed_m_s += (self.speed_sp_m_s - self.speed_m_s) * (
                1.0 - math.exp(-dt / self.SPEED_TAU_S)
            )
        load = clamp(
            self.CELL_K_LBF_RAD * self.x_rad + self.CELL_C_LBF_S_RAD * self.v_rad_s,
            self.CELL_LIMIT_LBF,
        )
        return self.x_rad, self.v_rad_s, load, self.speed_m_s

    def set_setpoints(self, steering_rad: float, speed_m_s: float) -> None:
        self.steering_sp_rad = steering_rad
        self.speed_sp_m_s = speed_m_s


class VehicleDriver(DeviceLoop):
    kind = VEHICLE
    default_rate_hz = 100.0
    default_command_timeout_s = 1.0

    def configure(self) -> None:
        # >>> LAB I/O: open the steering servo, the drive and the load cell here.
        self.hw = VehicleModel()
        self.steering_rad = 0.0
        self.speed_m_s = 0.0
        self.last_x_rad = 0.0

    def read_sensors(self) -> VehicleStateSample:
        # >>> LAB I/O: read the steering angle and rate, the load cell, the speed.
        x, v, load, speed = self.hw.read()
        self.last_x_rad = x
        return VehicleStateSample(
            x_a_rad=x, v_a_rad_s=v, load_cell_lbf=load, speed_m_s=speed, flags=0
        )

    def apply(self, command) -> None:
        self._setpoints(clamp(command.steering_rad, STEERING_LOCK_RAD), command.speed_m_s)

    def safe(self, entering: bool) -> None:
        # Hold the steering where it is when the safe state begins; stop.
        if entering:
            self.hold_rad = clamp(self.last_x_rad, STEERING_LOCK_RAD)
        self._setpoints(self.hold_rad, 0.0)

    def _setpoints(self, steering_rad: float, speed_m_s: float) -> None:
        # >>> LAB I/O: write the steering and speed setpoints.
        self.hw.set_setpoints(steering_rad, speed_m_s)
        self.steering_rad = steering_rad
        self.speed_m_s = speed_m_s

    def shutdown(self) -> None:
        # >>> LAB I/O: apply the brake, disable the drives, close the devices.
        pass

    def summary(self) -> dict:
        hw = getattr(self, "hw", None)
        return {
            "final_speed_m_s": getattr(self, "speed_m_s", 0.0),
            "final_steering_rad": round(getattr(self, "steering_rad", 0.0), 6),
            "measured_speed_m_s": round(hw.speed_m_s, 6) if hw else None,
        }


if __name__ == "__main__":
    sys.exit(main(VehicleDriver, __doc__.split("\n\n")[0]))
