//! The four sample types. Field order is the wire order; see `LAYOUT.md`.

use crate::layout::wire_struct;
use iceoryx2::prelude::ZeroCopySend;

wire_struct! {
    /// Master → shim → slave, published every master cycle (1 kHz).
    type_name = "telepass::CommandSample::v1";
    pub struct CommandSample {
        /// Sender loop index on the common run timeline + 1; a restarted process continues it.
        seq: u64 ["count"],
        /// CLOCK_MONOTONIC when the master published.
        t_send_ns: u64 ["ns"],
        /// Master wheel angle.
        x_m_rad: f64 ["rad"],
        /// Master wheel angular velocity.
        v_m_rad_s: f64 ["rad/s"],
        /// TDPA: the master's cumulative input energy (0 in other modes).
        energy_in_j: f64 ["J"],
        /// CLOCK_MONOTONIC when the shim received it (0 from the master).
        shim_rx_ns: u64 ["ns"],
        /// CLOCK_MONOTONIC when the shim republished it (0 from the master).
        shim_tx_ns: u64 ["ns"],
        /// Delay the shim's link model drew for this sample (0 from the master).
        requested_delay_ns: u64 ["ns"],
        /// Passivity mode: 0 off, 1 ptdpc, 2 tdpa.
        pc_mode: u32 ["enum"],
        /// Bit 0: master watchdog active; bit 1: passivity controller acting; bit 2: safe state.
        flags: u32 ["bits"],
    }
}

wire_struct! {
    /// Slave → shim → master, published every slave cycle (5 Hz). v2 carries
    /// back the newest command the slave had received, so the master measures
    /// the round trip on its own clock (no clock sync between hosts).
    type_name = "telepass::FeedbackSample::v2";
    pub struct FeedbackSample {
        /// Sender loop index on the common run timeline + 1; a restarted process continues it.
        seq: u64 ["count"],
        /// CLOCK_MONOTONIC when the slave published.
        t_send_ns: u64 ["ns"],
        /// Load-cell (tie-rod) force reading.
        f_s_lbf: f64 ["lbf"],
        /// The slave's actual position (vehicle: its steering angle).
        x_a_rad: f64 ["rad"],
        /// The slave's actual velocity (vehicle: its steering rate).
        v_a_rad_s: f64 ["rad/s"],
        /// Steering angle commanded to the servo (after the slave's controller).
        x_sc_rad: f64 ["rad"],
        /// TDPA: the slave's cumulative input energy (0 in other modes).
        energy_in_j: f64 ["J"],
        /// CLOCK_MONOTONIC when the shim received it (0 from the slave).
        shim_rx_ns: u64 ["ns"],
        /// CLOCK_MONOTONIC when the shim republished it (0 from the slave).
        shim_tx_ns: u64 ["ns"],
        /// Delay the shim's link model drew for this sample (0 from the slave).
        requested_delay_ns: u64 ["ns"],
        /// `seq` of the newest command the slave had received when it sent this (0: none yet).
        cmd_seq: u64 ["count"],
        /// That command's `t_send_ns`: the master's clock, echoed back unchanged.
        cmd_t_send_ns: u64 ["ns"],
        /// How long the slave held that command before sending this (its own clock, a duration).
        cmd_hold_ns: u64 ["ns"],
        /// Passivity mode: 0 off, 1 ptdpc, 2 tdpa.
        pc_mode: u32 ["enum"],
        /// Bit 0: slave watchdog active; bit 1: passivity controller acting; bit 2: safe state.
        flags: u32 ["bits"],
    }
}

wire_struct! {
    /// Heartbeat every process publishes on `status` (supervisor and peers listen).
    type_name = "telepass::StatusSample::v1";
    pub struct StatusSample {
        /// CLOCK_MONOTONIC when the heartbeat was written.
        t_ns: u64 ["ns"],
        /// Loop cycles completed so far.
        cycle: u64 ["count"],
        /// OS process id of the publisher.
        pid: u32 ["-"],
        /// 1 master, 2 slave, 3 shim, 4 supervisor, 5 bridge, 6 wheel plant, 7 vehicle plant.
        role: u32 ["enum"],
        /// 0 starting, 1 ready, 2 running, 3 safe_state, 4 stopping, 5 done.
        state: u32 ["enum"],
        /// Bit 0: SCHED_FIFO active; bit 1: memory locked; bit 2: a watchdog fired.
        flags: u32 ["bits"],
        /// Cycles whose deadline was missed (overruns).
        missed_deadlines: u64 ["count"],
        /// Samples rejected by validation, all reasons.
        rejected: u64 ["count"],
        /// Run the process belongs to (from `ControlSample::run_id`; 0 before start).
        run_id: u64 ["-"],
    }
}

wire_struct! {
    /// Supervisor → every process on `control`. v2 names the publisher's
    /// clock, so a process on another host (another CLOCK_MONOTONIC) can
    /// place the start on its own clock (`protocol::clock`).
    type_name = "telepass::ControlSample::v2";
    pub struct ControlSample {
        /// Identifies one experiment run; new run id ⇒ peers reset their sequence validators.
        run_id: u64 ["-"],
        /// 1 start, 2 stop.
        command: u32 ["enum"],
        /// The publisher's clock domain (a hash of its kernel's boot id; 0 unknown): equal ⇒ same CLOCK_MONOTONIC.
        clock_id: u32 ["-"],
        /// Common absolute CLOCK_MONOTONIC start time for all loops, on the publisher's clock.
        start_at_ns: u64 ["ns"],
        /// Run length after `start_at_ns`.
        duration_ns: u64 ["ns"],
        /// The publisher's CLOCK_MONOTONIC when it published.
        issued_ns: u64 ["ns"],
    }
}

wire_struct! {
    /// Interval statistics every process's writer thread publishes on `stats`
    /// (default every 0.25 s): what a monitor shows, without touching the
    /// loop or its files. Counters are cumulative; percentiles cover the
    /// interval only. Hops are `Hop` ids (1 master_to_shim, 2 shim_to_slave,
    /// 3 slave_to_shim, 4 shim_to_master; 0 none); probe names are up to 8
    /// ASCII bytes packed little-endian (`protocol::unpack_name`).
    type_name = "telepass::StatsSample::v1";
    pub struct StatsSample {
        /// CLOCK_MONOTONIC when written.
        t_ns: u64 ["ns"],
        /// Run time at the end of the interval.
        run_t_s: f64 ["s"],
        /// Length of the interval.
        interval_s: f64 ["s"],
        /// OS process id of the publisher.
        pid: u32 ["-"],
        /// 1 master, 2 slave, 3 shim.
        role: u32 ["enum"],
        /// 0 for the first start, +1 per restart.
        incarnation: u32 ["count"],
        /// Bit 0: the process's last interval (its loop ended).
        flags: u32 ["bits"],
        /// Loop cycles so far.
        cycles: u64 ["count"],
        /// Deadlines missed so far.
        missed_deadlines: u64 ["count"],
        /// Samples rejected by validation so far, all inputs.
        rejected: u64 ["count"],
        /// Cycles in the interval over its length.
        rate_hz: f64 ["Hz"],
        /// Wake-up latency over the interval, median.
        wake_p50_us: f64 ["µs"],
        /// Wake-up latency over the interval, 99th percentile.
        wake_p99_us: f64 ["µs"],
        /// Wake-up latency over the interval, largest.
        wake_max_us: f64 ["µs"],
        /// Execution time over the interval, 99th percentile.
        exec_p99_us: f64 ["µs"],
        /// First receiving hop (0: none).
        rx0_hop: u32 ["enum"],
        /// Second receiving hop (the shim's; 0: none).
        rx1_hop: u32 ["enum"],
        /// Samples received on the first hop so far.
        rx0_received: u64 ["count"],
        /// Of them rejected by validation.
        rx0_rejected: u64 ["count"],
        /// IPC latency on the first hop over the interval, median.
        rx0_latency_p50_us: f64 ["µs"],
        /// IPC latency on the first hop over the interval, 99th percentile.
        rx0_latency_p99_us: f64 ["µs"],
        /// Samples received on the second hop so far.
        rx1_received: u64 ["count"],
        /// Of them rejected by validation.
        rx1_rejected: u64 ["count"],
        /// IPC latency on the second hop over the interval, median.
        rx1_latency_p50_us: f64 ["µs"],
        /// IPC latency on the second hop over the interval, 99th percentile.
        rx1_latency_p99_us: f64 ["µs"],
        /// First sending hop (0: none).
        tx0_hop: u32 ["enum"],
        /// Second sending hop (0: none).
        tx1_hop: u32 ["enum"],
        /// Samples sent on the first hop so far.
        tx0_sent: u64 ["count"],
        /// Samples sent on the second hop so far.
        tx1_sent: u64 ["count"],
        /// Shim, forward: samples offered to the link model so far.
        fwd_offered: u64 ["count"],
        /// Shim, forward: lost by the link model so far.
        fwd_lost: u64 ["count"],
        /// Shim, forward: held by the delay line now.
        fwd_in_flight: u64 ["count"],
        /// Shim, forward: applied − requested delay over the interval, 99th percentile.
        fwd_delay_error_p99_us: f64 ["µs"],
        /// Shim, backward: samples offered to the link model so far.
        bwd_offered: u64 ["count"],
        /// Shim, backward: lost by the link model so far.
        bwd_lost: u64 ["count"],
        /// Shim, backward: held by the delay line now.
        bwd_in_flight: u64 ["count"],
        /// Shim, backward: applied − requested delay over the interval, 99th percentile.
        bwd_delay_error_p99_us: f64 ["µs"],
        /// Round trip from the feedback's echo over the interval, median (master).
        round_trip_p50_us: f64 ["µs"],
        /// End-to-end delay of the input (peer's send → this side's use,
        /// link delay included) over the interval, median (master, slave).
        e2e_p50_us: f64 ["µs"],
        /// The same, 99th percentile.
        e2e_p99_us: f64 ["µs"],
        /// Telemetry rows written to the CSV so far.
        rows_written: u64 ["count"],
        /// Rows the loop could not hand over (ring full) so far.
        rows_dropped: u64 ["count"],
        /// Resident set of the process.
        rss_kib: u64 ["KiB"],
        /// Name of probe 0 (a telemetry column), packed ASCII.
        probe0_name: u64 ["ascii8"],
        /// Probe 0: its last value in the interval.
        probe0_last: f64 ["row"],
        /// Probe 0: smallest value in the interval.
        probe0_min: f64 ["row"],
        /// Probe 0: largest value in the interval.
        probe0_max: f64 ["row"],
        /// Name of probe 1.
        probe1_name: u64 ["ascii8"],
        /// Probe 1: last value.
        probe1_last: f64 ["row"],
        /// Probe 1: smallest value.
        probe1_min: f64 ["row"],
        /// Probe 1: largest value.
        probe1_max: f64 ["row"],
        /// Name of probe 2.
        probe2_name: u64 ["ascii8"],
        /// Probe 2: last value.
        probe2_last: f64 ["row"],
        /// Probe 2: smallest value.
        probe2_min: f64 ["row"],
        /// Probe 2: largest value.
        probe2_max: f64 ["row"],
        /// Name of probe 3.
        probe3_name: u64 ["ascii8"],
        /// Probe 3: last value.
        probe3_last: f64 ["row"],
        /// Probe 3: smallest value.
        probe3_min: f64 ["row"],
        /// Probe 3: largest value.
        probe3_max: f64 ["row"],
    }
}

/// `StatsSample::flags` bits.
pub mod stats_flags {
    /// The process's loop has ended: this is its last interval.
    pub const FINAL: u32 = 1 << 0;
}

/// Packs up to 8 ASCII bytes of `name` into a u64 (little-endian), for the
/// stats sample's probe names.
pub const fn pack_name(name: &str) -> u64 {
    let b = name.as_bytes();
    let mut v = 0u64;
    let mut i = 0;
    while i < b.len() && i < 8 {
        v |= (b[i] as u64) << (8 * i);
        i += 1;
    }
    v
}

/// The name [`pack_name`] packed (trailing zero bytes dropped).
pub fn unpack_name(v: u64) -> String {
    v.to_le_bytes()
        .iter()
        .take_while(|b| **b != 0)
        .map(|b| char::from(*b))
        .collect()
}

/// `CommandSample::flags` / `FeedbackSample::flags` bits.
pub mod sample_flags {
    /// The sender's watchdog on its peer's stream has fired.
    pub const WATCHDOG: u32 = 1 << 0;
    /// The sender's passivity controller acted in this cycle.
    pub const PC_ACTIVE: u32 = 1 << 1;
    /// The sender is in its safe state.
    pub const SAFE_STATE: u32 = 1 << 2;
}

/// `StatusSample::flags` bits.
pub mod status_flags {
    pub const SCHED_FIFO: u32 = 1 << 0;
    pub const MEMORY_LOCKED: u32 = 1 << 1;
    pub const WATCHDOG_FIRED: u32 = 1 << 2;
}

/// Declares a `u32`-backed wire enum with a checked decoder; its names (in
/// JSON, logs and file names) come from the one [`names::names!`] table.
macro_rules! wire_enum {
    ($(#[doc = $d:literal])* $name:ident {
        $($(#[doc = $vd:literal])* $v:ident = $n:literal => $s:literal),+ $(,)?
    }) => {
        $(#[doc = $d])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
        #[repr(u32)]
        pub enum $name { $($(#[doc = $vd])* $v = $n),+ }
        names::names!($name { $($v => $s),+ }, serde);
        impl $name {
            pub const fn to_wire(self) -> u32 { self as u32 }
            pub const fn from_wire(v: u32) -> Option<Self> {
                match v { $($n => Some($name::$v),)+ _ => None }
            }
        }
    };
}

pub(crate) use wire_enum;

wire_enum! {
    /// `pc_mode` on the wire: `ptdpc::PcMode` as a `u32` (the one place they map).
    WirePcMode { Off = 0 => "off", Ptdpc = 1 => "ptdpc", Tdpa = 2 => "tdpa" }
}
impl From<ptdpc::PcMode> for WirePcMode {
    fn from(m: ptdpc::PcMode) -> Self {
        match m {
            ptdpc::PcMode::Off => WirePcMode::Off,
            ptdpc::PcMode::Ptdpc => WirePcMode::Ptdpc,
            ptdpc::PcMode::Tdpa => WirePcMode::Tdpa,
        }
    }
}
impl From<WirePcMode> for ptdpc::PcMode {
    fn from(m: WirePcMode) -> Self {
        match m {
            WirePcMode::Off => ptdpc::PcMode::Off,
            WirePcMode::Ptdpc => ptdpc::PcMode::Ptdpc,
            WirePcMode::Tdpa => ptdpc::PcMode::Tdpa,
        }
    }
}
wire_enum! {
    /// `StatusSample::role`; named in file names, logs and JSON.
    Role {
        Master = 1 => "master",
        Slave = 2 => "slave",
        Shim = 3 => "shim",
        Supervisor = 4 => "supervisor",
        Bridge = 5 => "bridge",
        /// `telepass plant --role wheel`: the simulated wheel as a device.
        Wheel = 6 => "wheel",
        /// `telepass plant --role vehicle`: the simulated vehicle as a device.
        Vehicle = 7 => "vehicle",
    }
}
impl Role {
    /// The three loop processes, in their start order under `telepass run`.
    pub const PROCESSES: [Role; 3] = [Role::Shim, Role::Slave, Role::Master];
    /// The simulated devices of `--hil`, started before [`Self::PROCESSES`]
    /// (the sides activate them before they report ready).
    pub const PLANTS: [Role; 2] = [Role::Wheel, Role::Vehicle];

    /// A `telepass plant --role {name}` process.
    pub const fn is_plant(self) -> bool {
        matches!(self, Role::Wheel | Role::Vehicle)
    }
}

wire_enum! {
    /// `StatusSample::state`.
    ProcState {
        Starting = 0 => "starting",
        Ready = 1 => "ready",
        Running = 2 => "running",
        SafeState = 3 => "safe_state",
        Stopping = 4 => "stopping",
        Done = 5 => "done",
    }
}
wire_enum! {
    /// `ControlSample::command`.
    ControlCommand { Start = 1 => "start", Stop = 2 => "stop" }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::WireLayout;
    use core::mem::{align_of, offset_of, size_of};

    // Hand-written wire contract: if one of these changes, bump the `::vN`.
    #[test]
    fn command_layout() {
        assert_eq!(size_of::<CommandSample>(), 72);
        assert_eq!(align_of::<CommandSample>(), 8);
        assert_eq!(offset_of!(CommandSample, seq), 0);
        assert_eq!(offset_of!(CommandSample, t_send_ns), 8);
        assert_eq!(offset_of!(CommandSample, x_m_rad), 16);
        assert_eq!(offset_of!(CommandSample, v_m_rad_s), 24);
        assert_eq!(offset_of!(CommandSample, energy_in_j), 32);
        assert_eq!(offset_of!(CommandSample, shim_rx_ns), 40);
        assert_eq!(offset_of!(CommandSample, shim_tx_ns), 48);
        assert_eq!(offset_of!(CommandSample, requested_delay_ns), 56);
        assert_eq!(offset_of!(CommandSample, pc_mode), 64);
        assert_eq!(offset_of!(CommandSample, flags), 68);
    }

    #[test]
    fn feedback_layout() {
        assert_eq!(size_of::<FeedbackSample>(), 112);
        assert_eq!(offset_of!(FeedbackSample, seq), 0);
        assert_eq!(offset_of!(FeedbackSample, t_send_ns), 8);
        assert_eq!(offset_of!(FeedbackSample, f_s_lbf), 16);
        assert_eq!(offset_of!(FeedbackSample, x_a_rad), 24);
        assert_eq!(offset_of!(FeedbackSample, v_a_rad_s), 32);
        assert_eq!(offset_of!(FeedbackSample, x_sc_rad), 40);
        assert_eq!(offset_of!(FeedbackSample, energy_in_j), 48);
        assert_eq!(offset_of!(FeedbackSample, shim_rx_ns), 56);
        assert_eq!(offset_of!(FeedbackSample, shim_tx_ns), 64);
        assert_eq!(offset_of!(FeedbackSample, requested_delay_ns), 72);
        assert_eq!(offset_of!(FeedbackSample, cmd_seq), 80);
        assert_eq!(offset_of!(FeedbackSample, cmd_t_send_ns), 88);
        assert_eq!(offset_of!(FeedbackSample, cmd_hold_ns), 96);
        assert_eq!(offset_of!(FeedbackSample, pc_mode), 104);
        assert_eq!(offset_of!(FeedbackSample, flags), 108);
    }

    #[test]
    fn status_and_control_layout() {
        assert_eq!(size_of::<StatusSample>(), 56);
        assert_eq!(offset_of!(StatusSample, t_ns), 0);
        assert_eq!(offset_of!(StatusSample, cycle), 8);
        assert_eq!(offset_of!(StatusSample, pid), 16);
        assert_eq!(offset_of!(StatusSample, role), 20);
        assert_eq!(offset_of!(StatusSample, state), 24);
        assert_eq!(offset_of!(StatusSample, flags), 28);
        assert_eq!(offset_of!(StatusSample, missed_deadlines), 32);
        assert_eq!(offset_of!(StatusSample, rejected), 40);
        assert_eq!(offset_of!(StatusSample, run_id), 48);

        assert_eq!(size_of::<ControlSample>(), 40);
        assert_eq!(offset_of!(ControlSample, run_id), 0);
        assert_eq!(offset_of!(ControlSample, command), 8);
        assert_eq!(offset_of!(ControlSample, clock_id), 12);
        assert_eq!(offset_of!(ControlSample, start_at_ns), 16);
        assert_eq!(offset_of!(ControlSample, duration_ns), 24);
        assert_eq!(offset_of!(ControlSample, issued_ns), 32);
    }

    #[test]
    fn tables_are_contiguous_and_cover_the_struct() {
        fn check<T: WireLayout>() {
            let mut next = 0;
            for f in T::FIELDS {
                assert_eq!(f.offset, next, "{} field {}", T::TYPE_NAME, f.name);
                next += f.size;
            }
            assert_eq!(next, T::SIZE, "{}", T::TYPE_NAME);
        }
        check::<CommandSample>();
        check::<FeedbackSample>();
        check::<StatusSample>();
        check::<ControlSample>();
    }

    #[test]
    fn iceoryx_type_names_are_versioned() {
        // SAFETY: `type_name` only returns the literal from `#[type_name]`.
        let names = unsafe {
            [
                <CommandSample as ZeroCopySend>::type_name(),
                <FeedbackSample as ZeroCopySend>::type_name(),
                <StatusSample as ZeroCopySend>::type_name(),
                <ControlSample as ZeroCopySend>::type_name(),
            ]
        };
        assert_eq!(
            names,
            [
                "telepass::CommandSample::v1",
                "telepass::FeedbackSample::v2",
                "telepass::StatusSample::v1",
                "telepass::ControlSample::v2",
            ]
        );
        assert_eq!(names[0], CommandSample::TYPE_NAME);
    }

    #[test]
    fn probe_names_pack_and_unpack() {
        assert_eq!(unpack_name(pack_name("po_m")), "po_m");
        assert_eq!(unpack_name(pack_name("v_pc")), "v_pc");
        assert_eq!(unpack_name(pack_name("longer_than_8")), "longer_t");
        assert_eq!(unpack_name(0), "");
    }

    #[test]
    fn wire_enums_round_trip_and_reject_unknown() {
        for m in WirePcMode::ALL {
            assert_eq!(WirePcMode::from_wire(m.to_wire()), Some(m));
            // The wire form and the mode are spelt alike.
            assert_eq!(m.name(), ptdpc::PcMode::from(m).name());
        }
        assert_eq!(WirePcMode::from_wire(3), None);
        for m in ptdpc::PcMode::ALL {
            assert_eq!(ptdpc::PcMode::from(WirePcMode::from(m)), m);
        }
        assert_eq!(Role::from_wire(0), None);
        assert_eq!(Role::from_wire(3), Some(Role::Shim));
        assert_eq!(ProcState::from_wire(5), Some(ProcState::Done));
        assert_eq!(ControlCommand::from_wire(2), Some(ControlCommand::Stop));
    }
}
