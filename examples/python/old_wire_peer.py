"""A peer speaking an older telepass wire version, for the bridge's type test.

It plays a slave from before `FeedbackSample::v2`: it announces itself as a
ready slave on `status` (so a master with `--start-now` starts), then
publishes `telepass::FeedbackSample::v1` (88 bytes, no command echo) on
`feedback/slave_to_master` at 5 Hz. Through a bridge to a current master,
none of those samples may arrive: the types differ, so iceoryx2's tunnel
keys them to another channel, and the bridge reports a type error.

Usage (iceoryx2's Python bindings, `pip install "iceoryx2==0.10.*"`):

    python3 examples/python/old_wire_peer.py --namespace NS [--seconds S]

Prints one JSON line at the end: {"published": N}.
"""

import argparse
import ctypes
import json
import os
import sys
import time

import iceoryx2 as iox2

sys.path.insert(0, os.path.dirname(__file__))
from subscribe_commands import mono_ns, namespace_prefix  # noqa: E402


class FeedbackSampleV1(ctypes.Structure):
    """The feedback sample before v2 added the command echo."""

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
        ("pc_mode", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "telepass::FeedbackSample::v1"


class StatusSample(ctypes.Structure):
    """`telepass::StatusSample::v1` (unchanged in the current version)."""

    _fields_ = [
        ("t_ns", ctypes.c_uint64),
        ("cycle", ctypes.c_uint64),
        ("pid", ctypes.c_uint32),
        ("role", ctypes.c_uint32),
        ("state", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("missed_deadlines", ctypes.c_uint64),
        ("rejected", ctypes.c_uint64),
        ("run_id", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        return "telepass::StatusSample::v1"


def service(node, name, payload, max_publishers):
    """Opens or creates with telepass's QoS (`ServiceQos::DATA`/`STATUS`)."""
    return (
        node.service_builder(iox2.ServiceName.new(name))
        .publish_subscribe(payload)
        .history_size(0)
        .subscriber_max_buffer_size(512)
        .max_publishers(max_publishers)
        .max_subscribers(max_publishers)
        .max_nodes(16)
        .enable_safe_overflow(True)
        .open_or_create()
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--namespace", required=True)
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args()

    config = iox2.config.default()
    config.global_cfg.prefix = iox2.FileName.new(namespace_prefix(args.namespace))
    node = (
        iox2.NodeBuilder.new()
        .config(config)
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )
    ns = args.namespace
    status = service(node, f"{ns}/status", StatusSample, 8).publisher_builder().create()
    feedback = (
        service(node, f"{ns}/feedback/slave_to_master", FeedbackSampleV1, 4)
        .publisher_builder()
        .create()
    )
    end = mono_ns() + int(args.seconds * 1e9)
    published, k = 0, 0
    while mono_ns() < end:
        now = mono_ns()
        beat = StatusSample(t_ns=now, cycle=k, pid=os.getpid(), role=2, state=1)
        status.send_copy(beat)
        if k % 2 == 0:
            sample = FeedbackSampleV1(seq=k // 2 + 1, t_send_ns=now, pc_mode=1)
            feedback.send_copy(sample)
            published += 1
        k += 1
        time.sleep(0.1)
    print(json.dumps({"published": published}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
