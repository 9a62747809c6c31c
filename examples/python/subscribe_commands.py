#!/usr/bin/env python3
"""Subscribe to a running telepass namespace from Python, using only the
documented wire layout (crates/protocol/LAYOUT.md, docs/foreign-clients.md).

Nothing here is generated from the Rust code: the payload structs, their
iceoryx2 type names, the service names and the shared-memory prefix are all
declared from the documentation, as any foreign client would have to.

Usage:

    pip install "iceoryx2==0.10.*"
    python3 examples/python/subscribe_commands.py --namespace NS [--count N]
        [--service command/master_to_shim | feedback/shim_to_master | ...]
        [--prefix PREFIX] [--timeout-s S]
    python3 examples/python/subscribe_commands.py --namespace NS --print-prefix

One JSON object per received sample goes to stdout (every payload field, plus
`rx_ns`, the CLOCK_MONOTONIC time this script took it). Exit status: 0 after
`--count` samples, 1 on timeout, 2 on a setup error (bad arguments, service
not found within the timeout, type mismatch).
"""

import argparse
import ctypes
import json
import sys
import time
from typing import NoReturn

import iceoryx2 as iox2


class CommandSample(ctypes.Structure):
    """`telepass::CommandSample::v1`: 72 bytes, align 8, little-endian."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("t_send_ns", ctypes.c_uint64),
        ("x_m_rad", ctypes.c_double),
        ("v_m_rad_s", ctypes.c_double),
        ("energy_in_j", ctypes.c_double),
        ("shim_rx_ns", ctypes.c_uint64),
        ("shim_tx_ns", ctypes.c_uint64),
        ("requested_delay_ns", ctypes.c_uint64),
        ("pc_mode", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        """The versioned name iceoryx2 compares when opening the service."""
        return "telepass::CommandSample::v1"


class FeedbackSample(ctypes.Structure):
    """`telepass::FeedbackSample::v2`: 112 bytes, align 8, little-endian."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("t_send_ns", ctypes.c_uint64),
        ("f_s_lbf", ctypes.c_double),
        ("x_a_rad", ctypes.c_double),
        ("v_a_rad_s", ctypes.c_double),
        ("x_sc_rad", ctypes.c_double),
        ("energy_in_j", ctypes.c_double),
        ("shim_rx_ns", ctypes.c_uint64),
        ("shim_tx_ns", ctypes.c_uint64),
        ("requested_delay_ns", ctypes.c_uint64),
        ("cmd_seq", ctypes.c_uint64),
        ("cmd_t_send_ns", ctypes.c_uint64),
        ("cmd_hold_ns", ctypes.c_uint64),
        ("pc_mode", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        """The versioned name iceoryx2 compares when opening the service."""
        return "telepass::FeedbackSample::v2"


# Documented size and field offsets; a mismatch means this file and LAYOUT.md
# disagree, and reading shared memory with it would be garbage.
_LAYOUT = {
    CommandSample: (
        72,
        [0, 8, 16, 24, 32, 40, 48, 56, 64, 68],
    ),
    FeedbackSample: (
        112,
        [0, 8, 16, 24, 32, 40, 48, 56, 64, 72, 80, 88, 96, 104, 108],
    ),
}

# Service (without the namespace) -> payload type, from LAYOUT.md "Services".
SERVICES = {
    "command/master_to_shim": CommandSample,
    "command/shim_to_slave": CommandSample,
    "feedback/slave_to_shim": FeedbackSample,
    "feedback/shim_to_master": FeedbackSample,
}


def fail(message: str) -> NoReturn:
    """Setup error: message on stderr, exit status 2."""
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)


def check_layout() -> None:
    """Checks the ctypes layout equals the documented one (x86-64/aarch64 ABI)."""
    if sys.byteorder != "little":
        fail("telepass samples are little-endian; this host is not")
    for cls, (size, offsets) in _LAYOUT.items():
        got = (
            ctypes.sizeof(cls),
            ctypes.alignment(cls),
            [getattr(cls, name).offset for name, _ in cls._fields_],
        )
        if got != (size, 8, offsets):
            fail(f"{cls.__name__}: size/align/offsets {got}, documented {size}/8/{offsets}")


def fnv1a64(data: bytes) -> int:
    """64-bit FNV-1a, as `protocol::ipc` uses it for the namespace hash."""
    h = 0xCBF29CE484222325
    for b in data:
        h ^= b
        h = (h * 0x00000100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def namespace_prefix(namespace: str) -> str:
    """iceoryx2 `global.prefix` of a telepass namespace: `tp_<clean>_<hash>_`.

    Mirrors `protocol::namespace_prefix`: every character outside
    `[A-Za-z0-9_-]` (including each non-ASCII character) becomes `_`, the
    result is cut to 40 characters, and the 16-hex-digit FNV-1a hash of the raw
    namespace's UTF-8 bytes keeps namespaces that sanitise alike apart.
    """
    if not namespace:
        raise ValueError("namespace must not be empty")
    ok = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_")
    clean = "".join(c if c in ok else "_" for c in namespace)[:40]
    return f"tp_{clean}_{fnv1a64(namespace.encode('utf-8')):016x}_"


def mono_ns() -> int:
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


def to_json(value: ctypes.Structure, rx_ns: int) -> str:
    """Every payload field in wire order, then `rx_ns`."""
    fields = {name: getattr(value, name) for name, _ in value._fields_}
    fields["rx_ns"] = rx_ns
    # Non-finite floats come out as NaN/Infinity, which strict JSON parsers
    # reject: a corrupt sample is then loud, not silently dropped.
    return json.dumps(fields)


def open_service(node, name, payload, deadline_ns):
    """Opens the existing service, retrying until `deadline_ns`: a client may
    start before the telepass process that creates it.

    `open()` without QoS calls only asserts the payload and user-header type
    (name, size, alignment); the runtime's QoS (`ServiceQos::DATA`) is
    accepted as the creator set it.
    """
    service_name = iox2.ServiceName.new(name)
    while True:
        try:
            return node.service_builder(service_name).publish_subscribe(payload).open()
        except iox2.PublishSubscribeOpenError as err:
            # Only a missing service is worth waiting for; anything else
            # (e.g. IncompatibleTypes: this layout is not the service's) is final.
            if str(err) != "DoesNotExist" or mono_ns() >= deadline_ns:
                fail(f"cannot open {name!r}: {err}")
            time.sleep(0.01)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--namespace", required=True, help="telepass --namespace")
    parser.add_argument(
        "--prefix",
        help="iceoryx2 global.prefix (default: derived from the namespace "
        "exactly as telepass does)",
    )
    parser.add_argument("--service", default="command/master_to_shim", choices=SERVICES)
    parser.add_argument("--count", type=int, default=100, help="samples to print")
    parser.add_argument("--timeout-s", type=float, default=10.0)
    parser.add_argument(
        "--buffer", type=int, default=256, help="subscriber buffer (≤ 512)"
    )
    parser.add_argument(
        "--print-prefix",
        action="store_true",
        help="print the derived prefix and exit",
    )
    args = parser.parse_args()

    check_layout()
    prefix = args.prefix or namespace_prefix(args.namespace)
    if args.print_prefix:
        print(prefix)
        return 0

    config = iox2.config.default()  # built-in defaults, like telepass
    config.global_cfg.prefix = iox2.FileName.new(prefix)
    node = (
        iox2.NodeBuilder.new()
        .config(config)
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )
    payload = SERVICES[args.service]
    deadline_ns = mono_ns() + int(args.timeout_s * 1e9)
    service = open_service(node, f"{args.namespace}/{args.service}", payload, deadline_ns)
    subscriber = service.subscriber_builder().buffer_size(args.buffer).create()

    got = 0
    while got < args.count:
        sample = subscriber.receive()
        if sample is None:
            if mono_ns() >= deadline_ns:
                print(f"timeout: {got}/{args.count} samples", file=sys.stderr)
                return 1
            time.sleep(0.001)
            continue
        # Copy out of shared memory, then hand the sample back at once: the
        # service allows only a couple of borrowed samples per subscriber.
        value = payload.from_buffer_copy(sample.payload().contents)
        rx_ns = mono_ns()
        sample.delete()
        print(to_json(value, rx_ns))
        got += 1
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
