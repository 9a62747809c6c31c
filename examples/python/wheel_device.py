#!/usr/bin/env python3
"""A haptic-wheel driver on the telepass device protocol (docs/hardware.md).

It serves `device/wheel/{state,command,status}` in a run's namespace: each
cycle it reads the wheel, publishes a `WheelStateSample`, takes the master's
`WheelCommandSample`s and applies the newest torque while active. The
protocol, lifecycle, validation and watchdog are `telepass_device.py`'s;
this file holds the hardware. Its "hardware" is a simulated wheel with a
simulated hand on the rim (`WheelModel`): a lab replaces the three marked
calls with its own I/O and keeps the rest.

Usage (`pip install "iceoryx2==0.10.*"`):

    python3 examples/python/wheel_device.py --namespace NS [--rate-hz 1000]
        [--command-timeout-s 0.05] [--duration-s S] [--prefix P] [--phase-us US]

Prints `ready` once it is inactive on its services, and on SIGTERM/SIGINT
(or after `--duration-s`) one JSON summary line, then exits 0.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from telepass_device import (  # noqa: E402
    HUMAN_TORQUE,
    WHEEL,
    DeviceLoop,
    WheelStateSample,
    main,
    mono_ns,
)

MOTOR_LIMIT_NM = 5.2


class WheelModel:
    """SIMULATED HARDWARE: replace with the lab's I/O.

    J dv/dt = tau_human - tau_motor - b v (positive motor torque resists
    positive motion), integrated over the real time between reads
    (semi-implicit Euler, viscous term implicit). The hand is a PD
    controller following a +-0.25 rad triangle of 10 s period; its torque
    is what a rim sensor would report.
    """

    J_KG_M2 = 0.0286
    B_NM_S_RAD = 0.05
    HAND_KP_NM_RAD = 5.0
    HAND_KD_NM_S_RAD = 0.9
    HAND_LIMIT_NM = 5.0
    REF_AMPLITUDE_RAD = 0.25
    REF_PERIOD_S = 10.0
    MAX_STEP_S = 0.1  # a stalled process does not fling the wheel

    def __init__(self):
        self.x_rad = 0.0
        self.v_rad_s = 0.0
        self.human_nm = 0.0
        self.motor_nm = 0.0
        self.t0_ns = mono_ns()
        self.last_ns = self.t0_ns

    def reference(self, t_s: float):
        """The triangle the hand follows: (angle, rate)."""
        a, period = self.REF_AMPLITUDE_RAD, self.REF_PERIOD_S
        p = (t_s / period) % 1.0
        slope = 4.0 * a / period
        if p < 0.25:
            return 4.0 * a * p, slope
        if p < 0.75:
            return a * (2.0 - 4.0 * p), -slope
        return 4.0 * a * (p - 1.0), slope

    def read(self):
        """(x, v, human torque, motor torque) now."""
        now = mono_ns()
        dt = min(max((now - self.last_ns) / 1e9, 0.0), self.MAX_STEP_S)
        self.last_ns = now
        j, b = self.J_KG_M2, self.B_NM_S_RAD
        self.v_rad_s = (self.v_rad_s + dt / j * (self.human_nm - self.motor_nm)) / (1.0 + dt * b / j)
        self.x_rad += self.v_rad_s * dt
        x_ref, v_ref = self.reference((now - self.t0_ns) / 1e9)
        tau = self.HAND_KP_NM_RAD * (x_ref - self.x_rad) + self.HAND_KD_NM_S_RAD * (v_ref - self.v_rad_s)
        self.human_nm = max(-self.HAND_LIMIT_NM, min(self.HAND_LIMIT_NM, tau))
        return self.x_rad, self.v_rad_s, self.human_nm, self.motor_nm

    def set_torque(self, nm: float) -> None:
        self.motor_nm = nm


class WheelDriver(DeviceLoop):
    kind = WHEEL
    default_rate_hz = 1000.0
    default_command_timeout_s = 0.05

    def configure(self) -> None:
        # >>> LAB I/O: open the motor drive and the encoder/torque sensor here.
        self.hw = WheelModel()
        self.torque_nm = 0.0

    def read_sensors(self) -> WheelStateSample:
        # >>> LAB I/O: read angle, rate and rim torque (drop HUMAN_TORQUE and
        # report 0 when the wheel has no torque sensor).
        x, v, human, motor = self.hw.read()
        return WheelStateSample(
            x_rad=x, v_rad_s=v, human_torque_nm=human, motor_torque_nm=motor,
            flags=HUMAN_TORQUE,
        )

    def apply(self, command) -> None:
        self._torque(max(-MOTOR_LIMIT_NM, min(MOTOR_LIMIT_NM, command.motor_torque_nm)))

    def safe(self, entering: bool) -> None:
        self._torque(0.0)

    def _torque(self, nm: float) -> None:
        # >>> LAB I/O: write the motor torque (positive resists positive motion).
        self.hw.set_torque(nm)
        self.torque_nm = nm

    def shutdown(self) -> None:
        # >>> LAB I/O: disable the drive and close the device.
        pass

    def summary(self) -> dict:
        return {
            "final_torque_nm": getattr(self, "torque_nm", 0.0),
            "final_x_rad": round(self.hw.x_rad, 6) if hasattr(self, "hw") else None,
        }


if __name__ == "__main__":
    sys.exit(main(WheelDriver, __doc__.split("\n\n")[0]))
