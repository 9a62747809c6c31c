"""The telepass device protocol in Python: wire structs, services and the
loop every driver runs (docs/hardware.md).

A driver serves one device, a haptic wheel or a vehicle, in the namespace of
a run: it publishes `device/<kind>/state` and `device/<kind>/status` and
takes `device/<kind>/command`. Declared from `crates/protocol/src/device.rs`
(field order = wire order, `#[repr(C)]`, little-endian, no padding) and
`crates/protocol/LAYOUT.md`; nothing is generated from the Rust code.

A driver is a `DeviceLoop` subclass that fills in its hardware's hooks:

    read_sensors()   -> a state sample; the loop sets `seq`, `stamp_ns` and
                        `flags` bit 1 (DEVICE_SAFE), the driver the rest
    apply(command)   -> actuate the newest accepted command; called every
                        cycle the device follows commands (zero-order hold)
    safe(entering)   -> no torque / hold the steering and stop; called every
                        cycle the device does not follow a command,
                        `entering` true on the first of them

and, when it needs them, `configure()` (open the I/O: unconfigured ->
inactive), `shutdown()` (close it) and `summary()` (its keys of the summary
line). `wheel_device.py` and `vehicle_device.py` are two complete drivers.
The loop, lifecycle, validation, watchdog and latency bookkeeping are here
and are the same for every driver.

Needs iceoryx2's Python bindings: `pip install "iceoryx2==0.10.*"`.
"""

import argparse
import ctypes
import ctypes.util
import json
import math
import os
import signal
import sys
import time
from collections import Counter
from dataclasses import dataclass
from typing import Dict, List, Optional

import iceoryx2 as iox2

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
# One copy of the prefix derivation for every Python example.
from subscribe_commands import fnv1a64, mono_ns, namespace_prefix  # noqa: E402,F401

# --------------------------------------------------------------------------
# Wire structs (crates/protocol/src/device.rs)
# --------------------------------------------------------------------------


class WheelStateSample(ctypes.Structure):
    """Wheel -> master on `device/wheel/state`: 56 bytes, align 8."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("x_rad", ctypes.c_double),
        ("v_rad_s", ctypes.c_double),
        ("human_torque_nm", ctypes.c_double),
        ("motor_torque_nm", ctypes.c_double),
        ("flags", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        return "telepass::WheelStateSample::v1"


class WheelCommandSample(ctypes.Structure):
    """Master -> wheel on `device/wheel/command`: 48 bytes, align 8."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("t_send_ns", ctypes.c_uint64),
        ("state_seq", ctypes.c_uint64),
        ("state_stamp_ns", ctypes.c_uint64),
        ("motor_torque_nm", ctypes.c_double),
        ("request", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "telepass::WheelCommandSample::v1"


class VehicleStateSample(ctypes.Structure):
    """Vehicle -> slave on `device/vehicle/state`: 56 bytes, align 8."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("x_a_rad", ctypes.c_double),
        ("v_a_rad_s", ctypes.c_double),
        ("load_cell_lbf", ctypes.c_double),
        ("speed_m_s", ctypes.c_double),
        ("flags", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        return "telepass::VehicleStateSample::v1"


class VehicleCommandSample(ctypes.Structure):
    """Slave -> vehicle on `device/vehicle/command`: 56 bytes, align 8."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("t_send_ns", ctypes.c_uint64),
        ("state_seq", ctypes.c_uint64),
        ("state_stamp_ns", ctypes.c_uint64),
        ("steering_rad", ctypes.c_double),
        ("speed_m_s", ctypes.c_double),
        ("request", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "telepass::VehicleCommandSample::v1"


class DeviceStatusSample(ctypes.Structure):
    """Device -> anyone on `device/<kind>/status`: 56 bytes, align 8."""

    _fields_ = [
        ("t_ns", ctypes.c_uint64),
        ("state_seq", ctypes.c_uint64),
        ("commands", ctypes.c_uint64),
        ("rejected", ctypes.c_uint64),
        ("watchdog_trips", ctypes.c_uint64),
        ("pid", ctypes.c_uint32),
        ("device", ctypes.c_uint32),
        ("lifecycle", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "telepass::DeviceStatusSample::v1"


# Size and field offsets from device.rs; a mismatch means this file and the
# protocol disagree, and shared memory read with it would be garbage.
LAYOUT = {
    WheelStateSample: (56, [0, 8, 16, 24, 32, 40, 48]),
    WheelCommandSample: (48, [0, 8, 16, 24, 32, 40, 44]),
    VehicleStateSample: (56, [0, 8, 16, 24, 32, 40, 48]),
    VehicleCommandSample: (56, [0, 8, 16, 24, 32, 40, 48, 52]),
    DeviceStatusSample: (56, [0, 8, 16, 24, 32, 40, 44, 48, 52]),
}


def check_layout() -> None:
    """Raises `RuntimeError` unless every struct has the wire's size, align 8
    and offsets on this host (little-endian, x86-64/aarch64 ABI)."""
    if sys.byteorder != "little":
        raise RuntimeError("telepass samples are little-endian; this host is not")
    for cls, (size, offsets) in LAYOUT.items():
        got = (
            ctypes.sizeof(cls),
            ctypes.alignment(cls),
            [getattr(cls, name).offset for name, _ in cls._fields_],
        )
        if got != (size, 8, offsets):
            raise RuntimeError(
                f"{cls.__name__}: size/align/offsets {got}, wire {size}/8/{offsets}"
            )


# --------------------------------------------------------------------------
# Enums, flags, limits
# --------------------------------------------------------------------------

# `Lifecycle` (status `lifecycle`, command `request`).
UNCONFIGURED, INACTIVE, ACTIVE, FINALIZED = 0, 1, 2, 3
LIFECYCLE_NAMES = {0: "unconfigured", 1: "inactive", 2: "active", 3: "finalized"}

# State `flags`.
HUMAN_TORQUE = 1 << 0  # wheel: human_torque_nm is measured
DEVICE_SAFE = 1 << 1  # the device follows no command now (watchdog, not active)
# Command `flags`.
SIDE_SAFE_STATE = 1 << 0  # the side is in its safe state
# Status `flags`.
STATUS_WATCHDOG = 1 << 0  # the device's command watchdog holds it safe now

# `DeviceLimits::default()`: loose envelopes that reject garbage.
MAX_ABS_ANGLE_RAD = math.pi
MAX_ABS_TORQUE_NM = 100.0
MAX_ABS_SPEED_M_S = 20.0

STATUS_PERIOD_NS = 50_000_000


@dataclass(frozen=True)
class DeviceKind:
    """`DeviceKind`: its wire value, name, samples and checked command fields."""

    wire: int
    name: str
    state: type
    command: type
    # (field, largest magnitude) of the command's floats.
    command_floats: tuple

    @property
    def state_service(self) -> str:
        return f"device/{self.name}/state"

    @property
    def command_service(self) -> str:
        return f"device/{self.name}/command"

    @property
    def status_service(self) -> str:
        return f"device/{self.name}/status"


WHEEL = DeviceKind(
    1, "wheel", WheelStateSample, WheelCommandSample,
    (("motor_torque_nm", MAX_ABS_TORQUE_NM),),
)
VEHICLE = DeviceKind(
    2, "vehicle", VehicleStateSample, VehicleCommandSample,
    (("steering_rad", MAX_ABS_ANGLE_RAD), ("speed_m_s", MAX_ABS_SPEED_M_S)),
)


# --------------------------------------------------------------------------
# iceoryx2: config, node, services with telepass's QoS
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class ServiceQos:
    """`protocol::ServiceQos`: every process opening a service must use the
    same values (safe overflow is always on)."""

    history_size: int
    buffer_size: int
    max_publishers: int
    max_subscribers: int
    max_nodes: int


QOS_DATA = ServiceQos(0, 512, 4, 4, 16)  # device state and command
QOS_STATUS = ServiceQos(0, 512, 8, 8, 16)  # device status

ROOT_ENV = "TELEPASS_IPC_ROOT"
MAX_ROOT_LEN = 96


def ipc_config(namespace: str, prefix: Optional[str] = None):
    """iceoryx2's built-in defaults with the namespace's `global.prefix` and,
    when `TELEPASS_IPC_ROOT` is set, its root path (as `protocol::ipc_config`)."""
    config = iox2.config.default()
    config.global_cfg.prefix = iox2.FileName.new(prefix or namespace_prefix(namespace))
    root = os.environ.get(ROOT_ENV, "")
    if root:
        if not root.endswith("/"):
            root += "/"
        if not root.startswith("/") or len(root.encode()) > MAX_ROOT_LEN:
            raise ValueError(
                f"{ROOT_ENV}={root!r}: must be absolute and at most {MAX_ROOT_LEN} bytes"
            )
        config.global_cfg.root_path = iox2.Path.new(root)
    return config


def make_node(namespace: str, name: str, prefix: Optional[str] = None):
    """A node without iceoryx2's signal handler (the driver's own decides),
    after removing what crashed processes of the namespace left behind."""
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(name))
        .config(ipc_config(namespace, prefix))
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )
    try:
        node.try_cleanup_dead_nodes()
    except Exception as err:  # another user's dead node: not ours to clean
        print(f"warning: cleaning dead nodes: {err}", file=sys.stderr)
    return node


def open_service(node, full_name: str, payload: type, qos: ServiceQos):
    """Opens `full_name`, or creates it when this process is the first: with
    exactly telepass's QoS, so either side may start first."""
    return (
        node.service_builder(iox2.ServiceName.new(full_name))
        .publish_subscribe(payload)
        .history_size(qos.history_size)
        .subscriber_max_buffer_size(qos.buffer_size)
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .max_nodes(qos.max_nodes)
        .enable_safe_overflow(True)
        .open_or_create()
    )


def open_publisher(node, namespace: str, service: str, payload: type, qos: ServiceQos):
    """(publisher, service) for `{namespace}/{service}`."""
    factory = open_service(node, f"{namespace}/{service}", payload, qos)
    return factory.publisher_builder().create(), factory


def open_subscriber(node, namespace: str, service: str, payload: type, qos: ServiceQos):
    """(subscriber, service) for `{namespace}/{service}`, buffer as the QoS."""
    factory = open_service(node, f"{namespace}/{service}", payload, qos)
    sub = (
        factory.subscriber_builder()
        .buffer_size(qos.buffer_size)
        .history_request(qos.history_size)
        .create()
    )
    return sub, factory


def remove_namespace_if_unused(namespace: str, prefix: Optional[str] = None) -> bool:
    """After this process's node is gone: when the namespace lists no node
    any more, removes iceoryx2's management segment that outlives every node
    (`<prefix>..._node.<version>.global_mgmt` in /dev/shm), as
    `protocol::cleanup_namespace` does at the end of a run. True if removed.
    A process starting meanwhile only gets a fresh node counter."""
    config = ipc_config(namespace, prefix)
    if iox2.Node.list(iox2.ServiceType.Ipc, config):
        return False
    wanted = prefix or namespace_prefix(namespace)
    removed = False
    try:
        names = os.listdir("/dev/shm")
    except OSError:
        return False
    for name in names:
        if name.startswith(wanted) and name.endswith(".global_mgmt"):
            try:
                os.remove(os.path.join("/dev/shm", name))
                removed = True
            except OSError:
                pass
    return removed


def drain(subscriber, payload: type) -> list:
    """Every queued sample, copied out of shared memory, oldest first."""
    out = []
    while True:
        sample = subscriber.receive()
        if sample is None:
            return out
        out.append(payload.from_buffer_copy(sample.payload().contents))
        sample.delete()


# --------------------------------------------------------------------------
# Clock: sleeping to absolute CLOCK_MONOTONIC times
# --------------------------------------------------------------------------


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


_TIMER_ABSTIME = 1
try:
    _libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
    _clock_nanosleep = _libc.clock_nanosleep
    _clock_nanosleep.argtypes = [
        ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec), ctypes.c_void_p,
    ]
    _clock_nanosleep.restype = ctypes.c_int
except (OSError, AttributeError):  # not Linux: a relative sleep instead
    _clock_nanosleep = None


def sleep_until(t_ns: int) -> None:
    """Sleeps until CLOCK_MONOTONIC reaches `t_ns` (clock_nanosleep with
    TIMER_ABSTIME: no drift accumulates). Returns early on a signal; the
    caller checks the time."""
    if _clock_nanosleep is not None:
        ts = _Timespec(t_ns // 1_000_000_000, t_ns % 1_000_000_000)
        _clock_nanosleep(time.CLOCK_MONOTONIC, _TIMER_ABSTIME, ctypes.byref(ts), None)
        return
    delay = t_ns - mono_ns()
    if delay > 0:
        time.sleep(delay / 1e9)


# --------------------------------------------------------------------------
# Validation and latency
# --------------------------------------------------------------------------


class CommandValidator:
    """The device's check of a command with `seq > 0`
    (`DeviceValidator::check_*_command`): floats finite and within the
    envelope, `seq` and `t_send_ns` strictly increasing, `request` 0, 1 or
    2. A rejected command moves neither the sequence nor the clock."""

    def __init__(self, kind: DeviceKind):
        self.kind = kind
        self.reset()

    def reset(self) -> None:
        """A new session (an activation): any `seq` and clock are accepted once."""
        self.last_seq: Optional[int] = None
        self.last_t_send_ns: Optional[int] = None

    def check(self, c) -> Optional[str]:
        """None when accepted, else the reason."""
        if self.last_seq is not None:
            if c.seq == self.last_seq:
                return "duplicate"
            if c.seq < self.last_seq:
                return "seq_backwards"
        if self.last_t_send_ns is not None and c.t_send_ns <= self.last_t_send_ns:
            return "stamp_backwards"
        for field, limit in self.kind.command_floats:
            value = getattr(c, field)
            if not math.isfinite(value):
                return f"non_finite:{field}"
            if abs(value) > limit:
                return f"out_of_range:{field}"
        if c.request not in (0, INACTIVE, ACTIVE):
            return "out_of_range:request"
        self.last_seq = c.seq
        self.last_t_send_ns = c.t_send_ns
        return None


class LatencyHistogram:
    """Sensing -> actuation latencies: exact to 1 us below 10 ms, three
    significant digits above; memory bounded by the spread, not the count."""

    def __init__(self):
        self.bins: Counter = Counter()
        self.count = 0
        self.max_ns = 0

    def record(self, ns: int) -> None:
        us = ns // 1000
        if us >= 10_000:
            scale = 10 ** (len(str(us)) - 3)
            us = us // scale * scale
        self.bins[us] += 1
        self.count += 1
        self.max_ns = max(self.max_ns, ns)

    def quantile_us(self, q: float) -> Optional[float]:
        if self.count == 0:
            return None
        rank = max(1, math.ceil(q * self.count))
        seen = 0
        for us in sorted(self.bins):
            seen += self.bins[us]
            if seen >= rank:
                return float(us)
        return float(max(self.bins))

    def summary(self) -> Dict[str, Optional[float]]:
        """count, p50, p99, max in us (null without samples)."""
        return {
            "count": self.count,
            "p50": self.quantile_us(0.50),
            "p99": self.quantile_us(0.99),
            "max": round(self.max_ns / 1000, 1) if self.count else None,
        }


# --------------------------------------------------------------------------
# The loop
# --------------------------------------------------------------------------


class DeviceLoop:
    """One device on the protocol: lifecycle, validation, watchdog, latency.

    Subclasses set `kind`, `default_rate_hz`, `default_command_timeout_s`
    and fill in the hooks (module docstring). Each cycle, on an absolute
    grid: drain every queued command (lifecycle requests, validation) and
    run the watchdog; read the sensors and publish one state, flagged
    DEVICE_SAFE unless this cycle follows a command; `apply` the newest
    accepted command or hold `safe` over the coming period; record the
    latencies; publish the status every 50 ms of the grid and at once on a
    lifecycle or watchdog change.
    """

    kind: DeviceKind = WHEEL
    default_rate_hz = 1000.0
    default_command_timeout_s = 0.05

    # ---- hooks a driver fills in ------------------------------------------

    def configure(self) -> None:
        """Open the hardware's I/O (unconfigured -> inactive)."""

    def read_sensors(self):
        """Read the sensors; return a `kind.state` sample."""
        raise NotImplementedError

    def apply(self, command) -> None:
        """Actuate `command` (the newest accepted one, every cycle it is followed)."""
        raise NotImplementedError

    def safe(self, entering: bool) -> None:
        """Hold the safe state: no torque, or hold the steering and stop."""
        raise NotImplementedError

    def shutdown(self) -> None:
        """Close the I/O (after the last `safe`)."""

    def summary(self) -> dict:
        """The driver's keys of the summary line (`final_torque_nm` ...)."""
        return {}

    # ---- the loop ------------------------------------------------------------

    def __init__(
        self,
        namespace: str,
        rate_hz: Optional[float] = None,
        command_timeout_s: Optional[float] = None,
        duration_s: Optional[float] = None,
        prefix: Optional[str] = None,
        phase_us: int = 250,
    ):
        self.namespace = namespace
        self.prefix = prefix
        self.rate_hz = self.default_rate_hz if rate_hz is None else rate_hz
        timeout_s = (
            self.default_command_timeout_s if command_timeout_s is None else command_timeout_s
        )
        if not (self.rate_hz > 0 and timeout_s > 0):
            raise ValueError("--rate-hz and --command-timeout-s must be positive")
        self.period_ns = max(1, round(1e9 / self.rate_hz))
        self.timeout_ns = round(timeout_s * 1e9)
        self.duration_ns = None if duration_s is None else round(duration_s * 1e9)
        self.phase_ns = phase_us * 1000 % self.period_ns
        self.pid = os.getpid()

        self.lifecycle = UNCONFIGURED
        self.state_seq = 0
        self.commands = 0
        self.rejected = 0
        self.rejects: Counter = Counter()
        self.requests = 0
        self.ignored_requests = 0
        self.watchdog_trips = 0
        self.overruns = 0
        self.latency = LatencyHistogram()
        self.validator = CommandValidator(self.kind)
        # The newest accepted command of this activation (None: none yet).
        self.newest = None
        self.last_accept_ns = 0
        self.tripped = False
        # Whether the last cycle held `safe` (None: nothing actuated yet).
        self.holding: Optional[bool] = None
        self.last_stamp_ns = 0
        self.status_due_ns = 0  # the heartbeat's next grid point
        self._stop = False
        self._configuring = False
        self.node = None
        self.state_pub = self.status_pub = self.command_sub = None
        self._ports: list = []
        self._factories: list = []

    def request_stop(self, *_args) -> None:
        self._stop = True

    def run(self) -> int:
        """Runs until SIGTERM/SIGINT or `duration_s`; 0 on a clean stop."""
        signal.signal(signal.SIGTERM, self.request_stop)
        signal.signal(signal.SIGINT, self.request_stop)
        ready = False
        rc = 0
        try:
            self._open()
            self._publish_status(mono_ns())  # unconfigured
            self._configuring = True
            self.configure()
            self._hold()
            self._set_lifecycle(INACTIVE, mono_ns())
            print("ready", flush=True)
            ready = True
            self._loop()
        except Exception as err:  # noqa: BLE001: any failure ends in the safe state
            print(f"error: {self.kind.name} driver: {err!r}", file=sys.stderr)
            rc = 1 if ready else 2
        finally:
            self._finish()
        return rc

    def _open(self) -> None:
        self.node = make_node(self.namespace, f"telepass-{self.kind.name}-driver", self.prefix)
        ns, k = self.namespace, self.kind
        state = open_service(self.node, f"{ns}/{k.state_service}", k.state, QOS_DATA)
        # One device per namespace: a second state stream (another driver,
        # or `telepass plant`) would interleave with ours at the side.
        others = state.dynamic_config.number_of_publishers
        if others:
            raise RuntimeError(
                f"{ns}/{k.state_service} already has {others} publisher(s): another "
                f"{k.name} device serves this namespace; stop it first"
            )
        self._factories = [state]
        self.state_pub = state.publisher_builder().create()
        self._ports.append(self.state_pub)
        self.status_pub, factory = open_publisher(
            self.node, ns, k.status_service, DeviceStatusSample, QOS_STATUS
        )
        self._ports.append(self.status_pub)
        self._factories.append(factory)
        self.command_sub, factory = open_subscriber(
            self.node, ns, k.command_service, k.command, QOS_DATA
        )
        self._ports.append(self.command_sub)
        self._factories.append(factory)

    def _loop(self) -> None:
        start = mono_ns()
        end_ns = None if self.duration_ns is None else start + self.duration_ns
        period = self.period_ns
        next_ns = (start // period + 1) * period + self.phase_ns
        while not self._stop:
            sleep_until(next_ns)
            if self._stop:
                break
            if mono_ns() < next_ns:  # woken early by a signal
                continue
            self._cycle(next_ns)
            next_ns += period
            after = mono_ns()
            if after >= next_ns:  # overran: skip the grid points already past
                missed = (after - next_ns) // period + 1
                self.overruns += missed
                next_ns += missed * period
            if end_ns is not None and after >= end_ns:
                break

    def _cycle(self, tick_ns: int) -> None:
        # Commands and the watchdog decide what this cycle actuates.
        now = mono_ns()
        was_tripped = self.tripped
        fresh = self._take_commands(now)
        if self.lifecycle == ACTIVE:
            if fresh:
                self.tripped = False
            elif (
                self.newest is not None
                and not self.tripped
                and now - self.last_accept_ns > self.timeout_ns
            ):
                # It was following a command that is now stale.
                self.tripped = True
                self.watchdog_trips += 1
        follow = self.lifecycle == ACTIVE and not self.tripped and self.newest is not None

        # Sense and publish, flagged with that decision.
        stamp = max(mono_ns(), self.last_stamp_ns + 1)
        self.last_stamp_ns = stamp
        state = self.read_sensors()
        self.state_seq += 1
        state.seq = self.state_seq
        state.stamp_ns = stamp
        if follow:
            state.flags &= ~DEVICE_SAFE
        else:
            state.flags |= DEVICE_SAFE
        self.state_pub.send_copy(state)

        # Actuate over the coming period.
        if follow:
            self.apply(self.newest)
            self.holding = False
        else:
            self._hold()
        actuated_ns = mono_ns()
        for c in fresh:
            if 0 < c.state_stamp_ns <= actuated_ns:
                self.latency.record(actuated_ns - c.state_stamp_ns)

        beat = tick_ns >= self.status_due_ns
        if beat:  # every 50 ms on the loop's grid, whatever else was sent
            due = self.status_due_ns + STATUS_PERIOD_NS
            self.status_due_ns = due if due > tick_ns else tick_ns + STATUS_PERIOD_NS
        if beat or self.tripped != was_tripped:
            self._publish_status(actuated_ns)

    def _take_commands(self, now: int) -> List:
        """Drains the command queue; returns the commands accepted while
        active this cycle (`newest` is the last of them)."""
        fresh: List = []
        for c in drain(self.command_sub, self.kind.command):
            if c.seq == 0:  # a lifecycle request only: never validated, never actuated
                self.requests += 1
                if c.request == ACTIVE:
                    self._activate(now)
                    fresh = []
                elif c.request == INACTIVE:
                    self._deactivate(now)
                    fresh = []
                else:
                    self.ignored_requests += 1
                continue
            reason = self.validator.check(c)
            if reason is not None:
                self._reject(reason)
                continue
            self.commands += 1
            if c.request == INACTIVE:
                self._deactivate(now)
                fresh = []
                continue
            if c.request == ACTIVE and self.lifecycle != ACTIVE:
                # Every side command asks for active: a driver that restarted
                # (inactive) comes back on the next one, which is the first
                # of its session (validated above: no reset).
                self.tripped = False
                self._set_lifecycle(ACTIVE, now)
            if self.lifecycle == ACTIVE:
                self.newest = c
                self.last_accept_ns = now
                fresh.append(c)
        return fresh

    def _reject(self, reason: str) -> None:
        self.rejected += 1
        self.rejects[reason] += 1

    def _activate(self, now: int) -> None:
        """A request for active: a new session (validation restarts, no
        command yet) and the watchdog clock starts now."""
        self.validator.reset()
        self.newest = None
        self.tripped = False
        self.last_accept_ns = now
        self._set_lifecycle(ACTIVE, now)

    def _deactivate(self, now: int) -> None:
        self.newest = None
        self.tripped = False
        self._set_lifecycle(INACTIVE, now)

    def _hold(self) -> None:
        self.safe(self.holding is not True)
        self.holding = True

    def _set_lifecycle(self, lifecycle: int, now: int) -> None:
        if lifecycle != self.lifecycle:
            self.lifecycle = lifecycle
            print(f"{self.kind.name}: {LIFECYCLE_NAMES[lifecycle]}", file=sys.stderr)
            self._publish_status(now)

    def _publish_status(self, now: int) -> None:
        watchdog = self.lifecycle == ACTIVE and self.tripped
        self.status_pub.send_copy(
            DeviceStatusSample(
                t_ns=now,
                state_seq=self.state_seq,
                commands=self.commands,
                rejected=self.rejected,
                watchdog_trips=self.watchdog_trips,
                pid=self.pid,
                device=self.kind.wire,
                lifecycle=self.lifecycle,
                flags=STATUS_WATCHDOG if watchdog else 0,
            )
        )

    def _finish(self) -> None:
        """Safe state, finalized status, summary line; the ports and the node
        are released whatever fails before."""
        if not self._ports:  # refused before it served anything
            self._release()
            return
        try:
            if self._configuring:  # there is (or may be) hardware to hold
                try:
                    self._hold()
                except Exception as err:  # noqa: BLE001
                    print(f"error: {self.kind.name} safe state: {err!r}", file=sys.stderr)
                try:
                    self.shutdown()
                except Exception as err:  # noqa: BLE001
                    print(f"error: {self.kind.name} shutdown: {err!r}", file=sys.stderr)
            self.lifecycle = FINALIZED
            self.tripped = False
            if self.status_pub is not None:
                self._publish_status(mono_ns())
            print(f"{self.kind.name}: finalized", file=sys.stderr)
            line = {
                "device": self.kind.name,
                "states": self.state_seq,
                "commands": self.commands,
                "rejected": self.rejected,
                "watchdog_trips": self.watchdog_trips,
                "latency_us": self.latency.summary(),
            }
            try:
                line.update(self.summary())
            except Exception as err:  # noqa: BLE001
                print(f"error: {self.kind.name} summary: {err!r}", file=sys.stderr)
            line.update(
                {
                    "requests": self.requests,
                "ignored_requests": self.ignored_requests,
                    "overruns": self.overruns,
                    "rejected_by_reason": dict(self.rejects),
                }
            )
            print(json.dumps(line), flush=True)
        finally:
            self._release()

    def _release(self) -> None:
        for port in self._ports:
            port.delete()
        self._ports = []
        if self.node is not None:
            self._factories = []
            self.node = None  # the last reference: iceoryx2 removes the node
            try:
                remove_namespace_if_unused(self.namespace, self.prefix)
            except Exception as err:  # noqa: BLE001: best effort
                print(f"warning: namespace cleanup: {err!r}", file=sys.stderr)


# --------------------------------------------------------------------------
# Command line shared by the drivers
# --------------------------------------------------------------------------


def main(driver: type, description: str, argv=None) -> int:
    """Parses the common arguments and runs `driver` (a `DeviceLoop`)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--namespace", required=True, help="the run's telepass --namespace")
    parser.add_argument(
        "--rate-hz", type=float, default=driver.default_rate_hz,
        help=f"loop rate (default {driver.default_rate_hz:g})",
    )
    parser.add_argument(
        "--command-timeout-s", type=float, default=driver.default_command_timeout_s,
        help="the driver's watchdog: no accepted command for longer -> safe state "
        f"(default {driver.default_command_timeout_s:g})",
    )
    parser.add_argument(
        "--duration-s", type=float, help="stop after this long, as on SIGTERM"
    )
    parser.add_argument(
        "--prefix", help="iceoryx2 global.prefix (default: derived from the namespace)"
    )
    parser.add_argument(
        "--phase-us", type=int, default=250,
        help="the grid sits this far after each whole period of CLOCK_MONOTONIC "
        "(default 250, as [hardware] phase_us)",
    )
    args = parser.parse_args(argv)
    try:
        check_layout()
        ipc_config(args.namespace, args.prefix)  # a bad namespace or root: exit 2
        loop = driver(
            args.namespace,
            rate_hz=args.rate_hz,
            command_timeout_s=args.command_timeout_s,
            duration_s=args.duration_s,
            prefix=args.prefix,
            phase_us=args.phase_us,
        )
    except (RuntimeError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return loop.run()
