//! The TOML file as written: one serde struct per table, every key optional
//! with its default. Values are checked by `schema` (types, enum names,
//! integer ranges) before serde sees them and by `validate` afterwards, so
//! deserialising into these structs cannot fail on a file that passed the
//! schema.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct File {
    pub experiment: ExperimentSection,
    pub scenario: ScenarioSection,
    pub rates: Rates,
    pub operator: Operator,
    pub reference: Reference,
    pub wheel: Wheel,
    pub steering: Steering,
    pub road: Road,
    pub coupling: Coupling,
    pub ptdpc: PtdpcSection,
    pub link: LinkSection,
    pub realtime: Realtime,
    pub runtime: Runtime,
    pub output: Output,
    pub monitor: Monitor,
    pub hardware: Hardware,
    pub deploy: Deploy,
    pub bridge: BridgeSection,
    pub two_mass_pd: TwoMassPd,
    pub wall_contact: WallContact,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct ExperimentSection {
    pub name: String,
    pub duration_s: f64,
    pub seed: u64,
    pub pc: Vec<ptdpc::PcMode>,
}

impl Default for ExperimentSection {
    fn default() -> Self {
        Self {
            name: "paper".into(),
            duration_s: 40.0,
            seed: 1,
            pc: vec![ptdpc::PcMode::Off, ptdpc::PcMode::Ptdpc],
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct Rates {
    pub master_hz: f64,
    pub slave_hz: f64,
}

impl Default for Rates {
    fn default() -> Self {
        Self {
            master_hz: 1000.0,
            slave_hz: 5.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct Operator {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    pub torque_limit_nm: f64,
    pub integral_limit_nm: f64,
}

impl Default for Operator {
    fn default() -> Self {
        Self {
            kp: 5.0,
            ki: 1.0,
            kd: 0.9,
            torque_limit_nm: 5.0,
            integral_limit_nm: 2.0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum WaveformName {
    Triangle,
    Sawtooth,
    Sine,
    Step,
    Trace,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct Reference {
    pub waveform: WaveformName,
    pub amplitude_rad: f64,
    pub period_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trace_file: Option<String>,
}

impl Default for Reference {
    fn default() -> Self {
        Self {
            waveform: WaveformName::Triangle,
            amplitude_rad: 0.25,
            period_s: 10.0,
            trace_file: None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct Wheel {
    pub inertia_kg_m2: f64,
    pub viscous_nm_s_rad: f64,
    pub motor_torque_limit_nm: f64,
}

impl Default for Wheel {
    fn default() -> Self {
        Self {
            inertia_kg_m2: 0.0286,
            viscous_nm_s_rad: 0.02,
            motor_torque_limit_nm: 5.2,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct Steering {
    pub limit_rad: f64,
    pub rate_limit_rad_s: f64,
    pub time_constant_s: f64,
    pub physics_step_s: f64,
    pub speed_m_s: f64,
}

impl Default for Steering {
    fn default() -> Self {
        Self {
            limit_rad: 0.3,
            rate_limit_rad_s: 0.6,
            time_constant_s: 0.15,
            physics_step_s: 0.001,
            speed_m_s: 0.2,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct Road {
    pub stiffness_lbf_rad: f64,
    pub damping_lbf_s_rad: f64,
    pub noise_lbf: f64,
    pub range_lbf: f64,
}

impl Default for Road {
    fn default() -> Self {
        Self {
            stiffness_lbf_rad: 300.0,
            damping_lbf_s_rad: 60.0,
            noise_lbf: 0.5,
            range_lbf: 250.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct Coupling {
    pub feedback_gain_nm_per_lbf: f64,
    pub steering_ratio: f64,
}

impl Default for Coupling {
    fn default() -> Self {
        Self {
            feedback_gain_nm_per_lbf: 1.0 / 270.0,
            steering_ratio: 2.0 / 3.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct PtdpcSection {
    pub master: MasterPc,
    pub slave: SlavePc,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct MasterPc {
    pub b: f64,
    pub min_velocity: f64,
    pub force_unit: crate::MasterForceUnit,
}

impl Default for MasterPc {
    fn default() -> Self {
        Self {
            b: 80.0,
            min_velocity: 1e-3,
            force_unit: crate::MasterForceUnit::LoadCellLbf,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct SlavePc {
    pub b: f64,
    pub min_force: f64,
    pub v_pc_gain: f64,
    pub force_unit: crate::SlaveForceUnit,
    pub velocity_unit: crate::SlaveVelocityUnit,
}

impl Default for SlavePc {
    fn default() -> Self {
        Self {
            b: 5.0,
            min_force: 1e-3,
            v_pc_gain: 2.0,
            force_unit: crate::SlaveForceUnit::Lbf,
            velocity_unit: crate::SlaveVelocityUnit::DegPerS,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct LinkSection {
    pub forward: LinkDir,
    pub backward: LinkDir,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum DelayName {
    Constant,
    Uniform,
    Normal,
    Trace,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum LossName {
    None,
    Bernoulli,
    GilbertElliott,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum ReorderName {
    DeliverAll,
    DropLate,
    Fifo,
}

/// One direction of the link. Every key of every model is accepted (and
/// validated) whatever model is selected, so switching `delay` by an override
/// never needs other keys added.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct LinkDir {
    pub delay: DelayName,
    pub delay_s: f64,
    pub min_s: f64,
    pub max_s: f64,
    pub mean_s: f64,
    pub std_s: f64,
    pub correlation: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trace_file: Option<String>,
    pub trace_repeat: bool,
    pub loss: LossName,
    pub loss_p: f64,
    pub p_good_to_bad: f64,
    pub p_bad_to_good: f64,
    pub loss_good: f64,
    pub loss_bad: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub relay_period_s: Option<f64>,
    pub reorder: ReorderName,
    pub capacity: usize,
}

impl Default for LinkDir {
    fn default() -> Self {
        Self {
            delay: DelayName::Normal,
            delay_s: 0.15,
            min_s: 0.05,
            max_s: 0.3,
            mean_s: 0.15,
            std_s: 0.03,
            correlation: 0.5,
            trace_file: None,
            trace_repeat: true,
            loss: LossName::Bernoulli,
            loss_p: 0.02,
            p_good_to_bad: 0.01,
            p_bad_to_good: 0.3,
            loss_good: 0.0,
            loss_bad: 0.5,
            // Absent = no relay quantisation; paper.toml sets the paper's 0.1 s.
            relay_period_s: None,
            reorder: ReorderName::DropLate,
            capacity: 4096,
        }
    }
}

/// `[realtime]`: scheduling of the three processes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Realtime {
    /// CPU to pin the master loop to; `None` = not pinned.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub master_core: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slave_core: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shim_core: Option<usize>,
    /// CPU of each process's writer thread (telemetry rows, live
    /// statistics); `None` = not pinned.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub writer_core: Option<usize>,
    /// SCHED_FIFO priorities, 1..=99.
    pub master_priority: u8,
    pub slave_priority: u8,
    pub shim_priority: u8,
    /// The writer threads' SCHED_FIFO priority, below every loop's; 0 =
    /// SCHED_OTHER.
    pub writer_priority: u8,
    /// Hold `/dev/cpu_dma_latency` at this many µs while a process runs (as
    /// cyclictest does); -1 = leave the CPU idle policy alone.
    pub cpu_dma_latency_us: i64,
    /// The slave drains its subscriber this often between steps (a command's
    /// receive time is known to within this); a divisor of its step period.
    pub slave_poll_us: u64,
    /// The shim's poll period for new samples (releases wake it on their own
    /// due times, whatever this is).
    pub shim_poll_us: u64,
    /// The slave's and the shim's grids sit this far after the master's
    /// deadlines, so their wake-ups never share an instant with the master's.
    pub poll_offset_us: u64,
    pub mlockall: bool,
    pub overrun_policy: OverrunPolicy,
    /// Stack pre-faulted at start so the loop never page-faults on it.
    pub prefault_stack_kib: usize,
}

impl Default for Realtime {
    fn default() -> Self {
        Self {
            master_core: None,
            slave_core: None,
            shim_core: None,
            writer_core: None,
            master_priority: 80,
            slave_priority: 70,
            shim_priority: 75,
            writer_priority: 0,
            cpu_dma_latency_us: 0,
            slave_poll_us: 1000,
            shim_poll_us: 1000,
            poll_offset_us: 500,
            mlockall: true,
            overrun_policy: OverrunPolicy::Skip,
            prefault_stack_kib: 256,
        }
    }
}

/// What a periodic loop does after missing deadlines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OverrunPolicy {
    /// Drop the missed periods and re-anchor to the next future deadline.
    Skip,
    /// Run the missed cycles back to back.
    CatchUp,
}

/// `[runtime]`: process supervision, watchdogs, IPC naming.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Runtime {
    /// iceoryx2 service-name prefix and shared-memory prefix; `[A-Za-z0-9_-]{1,32}`.
    pub namespace: String,
    /// Master: feedback older than this trips the watchdog.
    pub feedback_timeout_s: f64,
    /// Master: after a trip, ramp the feedback force to zero over this.
    pub feedback_ramp_s: f64,
    /// Slave: commands older than this hold the steering and stop the vehicle.
    pub command_timeout_s: f64,
    /// Both sides: after a watchdog trip, samples that must arrive before the
    /// side leaves its safe state (1: the first clears it).
    pub recovery_samples: u32,
    pub restart: RestartPolicy,
    pub max_restarts: u32,
    pub heartbeat_hz: f64,
    /// Interval histograms go to `.hlog`, and the snapshot is rewritten, this often.
    pub hlog_interval_s: f64,
    /// Interval statistics for monitors (`{namespace}/stats`), this often.
    pub stats_interval_s: f64,
    pub startup_timeout_s: f64,
    /// Both sides on `[hardware]` devices: no valid state newer than this
    /// puts the side in its safe state (no torque; hold the steering and
    /// stop the vehicle). The activation before the start waits up to
    /// `startup_timeout_s`.
    pub device_timeout_s: f64,
}

impl Default for Runtime {
    fn default() -> Self {
        Self {
            namespace: "telepass".into(),
            feedback_timeout_s: 0.6,
            feedback_ramp_s: 0.2,
            command_timeout_s: 1.0,
            recovery_samples: 1,
            restart: RestartPolicy::OnFailure,
            max_restarts: 3,
            heartbeat_hz: 10.0,
            hlog_interval_s: 1.0,
            stats_interval_s: 0.25,
            startup_timeout_s: 10.0,
            device_timeout_s: 0.05,
        }
    }
}

/// Whether the supervisor restarts a failed process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RestartPolicy {
    Never,
    OnFailure,
}

/// `[output]`: where a run writes its results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Output {
    /// Output directory, as written (relative paths are relative to the
    /// process's working directory, not to the config file).
    pub dir: PathBuf,
    pub telemetry: bool,
    /// Real-time processes: telemetry rows go from the loop's ring to the
    /// CSV this often (a crash loses at most about this much).
    pub flush_interval_s: f64,
    pub plots: bool,
}

impl Default for Output {
    fn default() -> Self {
        Self {
            dir: PathBuf::from("out"),
            telemetry: true,
            flush_interval_s: 0.05,
            plots: true,
        }
    }
}

/// `[monitor]`: what watches a run live.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Monitor {
    /// `run`/`soak` serve the run to Foxglove on this address (`HOST:PORT`
    /// or `PORT`), as `--foxglove ADDR` does; the flag wins. None: no server.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub foxglove: Option<String>,
}

/// `[hardware]`: what each side of the vehicle scenario drives, and how
/// `telepass plant` serves the simulated hardware as a device.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Hardware {
    /// The master's wheel: the model inside the master, or a device process.
    pub wheel: HardwareSource,
    /// The slave's vehicle: the model inside the slave, or a device process.
    pub vehicle: HardwareSource,
    /// `telepass plant --role wheel`: its loop rate.
    pub wheel_hz: f64,
    /// `telepass plant --role vehicle`: its loop rate.
    pub vehicle_hz: f64,
    /// The plants' grid sits this far after each whole period of
    /// CLOCK_MONOTONIC, off the master's and the slave's instants.
    pub phase_us: u64,
    /// The wheel plant's core (none: `realtime.shim_core`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wheel_core: Option<usize>,
    /// The vehicle plant's core (none: `realtime.slave_core`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vehicle_core: Option<usize>,
    /// SCHED_FIFO priority of both plants.
    pub plant_priority: u8,
    /// The wheel plant's own watchdog: no valid command newer than this →
    /// zero torque.
    pub wheel_command_timeout_s: f64,
    /// The vehicle plant's own watchdog: no valid command newer than this →
    /// hold the steering, stop (commands come at the slave's 5 Hz).
    pub vehicle_command_timeout_s: f64,
}

impl Default for Hardware {
    fn default() -> Self {
        Self {
            wheel: HardwareSource::Model,
            vehicle: HardwareSource::Model,
            wheel_hz: 1000.0,
            vehicle_hz: 100.0,
            phase_us: 250,
            wheel_core: None,
            vehicle_core: None,
            plant_priority: 72,
            wheel_command_timeout_s: 0.05,
            vehicle_command_timeout_s: 1.0,
        }
    }
}

impl Hardware {
    /// Whether any side drives a device process.
    pub fn uses_devices(&self) -> bool {
        self.wheel == HardwareSource::Device || self.vehicle == HardwareSource::Device
    }
}

/// Where a side's hardware is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HardwareSource {
    /// The simulated model, inside the side's process (today's runs).
    #[default]
    Model,
    /// A device process on the device protocol (`{ns}/device/...`): a
    /// driver, or `telepass plant`.
    Device,
    /// The wheel's model read one device cycle late, in the side's process:
    /// the in-process twin of a run whose wheel is `telepass plant`
    /// (`teleop::hardware::OneCycleLate`). The wheel's only.
    ModelLate,
}

names::names!(HardwareSource { Model => "model", Device => "device", ModelLate => "model_late" }, serde);

/// `[scenario]`: which pair of devices the experiment runs.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct ScenarioSection {
    pub kind: crate::ScenarioKind,
}

/// `[two_mass_pd]`: two equal masses coupled by PD on the delayed
/// position/velocity difference (translational; SI).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct TwoMassPd {
    pub mass_kg: f64,
    pub damping_n_s_m: f64,
    pub kp_n_m: f64,
    pub kd_n_s_m: f64,
    pub x0_master_m: f64,
    pub x0_slave_m: f64,
    pub v0_master_m_s: f64,
    pub v0_slave_m_s: f64,
    pub force_limit_n: f64,
}

impl Default for TwoMassPd {
    fn default() -> Self {
        Self {
            mass_kg: 1.0,
            damping_n_s_m: 0.5,
            kp_n_m: 20.0,
            kd_n_s_m: 2.0,
            x0_master_m: 0.0,
            x0_slave_m: 0.0,
            v0_master_m_s: 0.1,
            v0_slave_m_s: 0.0,
            force_limit_n: 1000.0,
        }
    }
}

/// `[wall_contact]`: a human model pushes the master; the slave tracks the
/// delayed master position and meets a stiff wall (position-force).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct WallContact {
    /// Each side's actuator force limit (N).
    pub force_limit_n: f64,
    pub human: WallHuman,
    pub master: WallBody,
    pub slave: WallSlave,
    pub wall: Wall,
}

impl Default for WallContact {
    fn default() -> Self {
        Self {
            force_limit_n: 500.0,
            human: WallHuman::default(),
            master: WallBody::default(),
            slave: WallSlave::default(),
            wall: Wall::default(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct WallHuman {
    pub stiffness_n_m: f64,
    pub damping_n_s_m: f64,
    pub target_m: f64,
    pub approach_speed_m_s: f64,
}

impl Default for WallHuman {
    fn default() -> Self {
        Self {
            stiffness_n_m: 200.0,
            damping_n_s_m: 10.0,
            target_m: 0.1,
            approach_speed_m_s: 0.1,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct WallBody {
    pub mass_kg: f64,
    pub damping_n_s_m: f64,
}

impl Default for WallBody {
    fn default() -> Self {
        Self {
            mass_kg: 0.5,
            damping_n_s_m: 1.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct WallSlave {
    pub mass_kg: f64,
    pub damping_n_s_m: f64,
    pub kp_n_m: f64,
    pub kd_n_s_m: f64,
}

impl Default for WallSlave {
    fn default() -> Self {
        Self {
            mass_kg: 0.5,
            damping_n_s_m: 1.0,
            kp_n_m: 2000.0,
            kd_n_s_m: 40.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct Wall {
    pub position_m: f64,
    pub stiffness_n_m: f64,
    pub damping_n_s_m: f64,
}

impl Default for Wall {
    fn default() -> Self {
        Self {
            position_m: 0.05,
            stiffness_n_m: 10_000.0,
            damping_n_s_m: 5.0,
        }
    }
}

/// `[deploy]`: where the processes run, and what `telepass deploy systemd`
/// writes into the unit files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Deploy {
    pub shim: ShimPlacement,
    /// Master and slave run on two hosts, joined by `telepass bridge` on each.
    pub bridged: bool,
    /// The `telepass` binary the units start.
    pub binary: PathBuf,
    /// Result folder of the units (each role writes `<role>-<inc>.*` there).
    pub result_dir: PathBuf,
    /// Folder of the units' log files (stdout and stderr of each role).
    pub log_dir: PathBuf,
}

impl Deploy {
    /// The bridges a start waits for: one per host when bridged.
    pub fn bridges(&self) -> usize {
        if self.bridged { 2 } else { 0 }
    }
}

impl Default for Deploy {
    fn default() -> Self {
        Self {
            shim: ShimPlacement::WithMaster,
            bridged: false,
            binary: PathBuf::from("/usr/local/bin/telepass"),
            result_dir: PathBuf::from("/var/lib/telepass"),
            log_dir: PathBuf::from("/var/log/telepass"),
        }
    }
}

/// Where the shim runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShimPlacement {
    /// On the master's host: the bridge carries `shim_to_slave` and `slave_to_shim`.
    WithMaster,
    /// On the slave's host: the bridge carries `master_to_shim` and `shim_to_master`.
    WithSlave,
    /// No shim: the sides meet on `master_to_slave` and `slave_to_master`;
    /// the real network (or shared memory) is the link and `[link]` is unused.
    None,
}

impl ShimPlacement {
    pub fn has_shim(self) -> bool {
        self != ShimPlacement::None
    }
}

names::names!(ShimPlacement {
    WithMaster => "with_master",
    WithSlave => "with_slave",
    None => "none",
}, serde);

/// `[bridge]` as written: TLS files (relative to the config's folder), the
/// outbound poll period and the status line interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct BridgeSection {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tls_root_ca: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tls_cert: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tls_key: Option<String>,
    pub poll_us: u64,
    pub status_interval_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub core: Option<usize>,
    pub nice: i32,
}

impl Default for BridgeSection {
    fn default() -> Self {
        Self {
            tls_root_ca: None,
            tls_cert: None,
            tls_key: None,
            poll_us: 500,
            status_interval_s: 2.0,
            core: None,
            nice: -10,
        }
    }
}

/// `[bridge]` after validation.
#[derive(Debug, Clone, PartialEq)]
pub struct Bridge {
    /// Mutual TLS: every peer must present a certificate signed by the CA.
    pub tls: Option<Tls>,
    /// How often the bridge looks for local samples to send.
    pub poll_us: u64,
    /// How often the bridge prints its status line while it has no peer.
    pub status_interval_s: f64,
    /// CPU of the bridge and its Zenoh threads (None: not pinned).
    pub core: Option<usize>,
    /// Nice value of the bridge and its Zenoh threads (SCHED_OTHER): above
    /// best-effort load, so a busy box does not starve the path to the other
    /// host, yet never above a loop. Not SCHED_FIFO: Zenoh's threads would
    /// inherit it, and FIFO threads of one priority do not share a CPU.
    pub nice: i32,
}

/// The files of mutual TLS, resolved against the config's folder and
/// checked to be readable.
#[derive(Debug, Clone, PartialEq)]
pub struct Tls {
    pub root_ca: PathBuf,
    pub cert: PathBuf,
    pub key: PathBuf,
}
