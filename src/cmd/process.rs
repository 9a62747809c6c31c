//! `telepass master|slave|shim`: one real-time process each. Started by
//! `telepass run`, or by hand (see `--start-now`).

use super::common::load_experiment;
use anyhow::{Context, Result};
use protocol::Role;
use results::ProcessResult;
use runtime::{ProcessOpts, RuntimeError};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, clap::Args)]
pub struct ProcessArgs {
    /// Experiment TOML (default: the embedded paper.toml preset). Use the same one for all three.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Passivity mode (default: the preset's first).
    #[arg(long, value_name = "MODE")]
    pc: Option<ptdpc::PcMode>,
    /// iceoryx2 namespace (default: the preset's runtime.namespace).
    #[arg(long, value_name = "NS")]
    namespace: Option<String>,
    /// Obey only the start command of this run (set by `telepass run`).
    #[arg(long, value_name = "N")]
    run_id: Option<u64>,
    /// Folder for <role>-<incarnation>.{json,csv,hlog} (default: <output.dir>/processes).
    #[arg(long, value_name = "DIR")]
    result_dir: Option<PathBuf>,
    /// Restart count (set by `telepass run` when it restarts a crashed process).
    #[arg(long, value_name = "N", default_value_t = 0)]
    incarnation: u32,
    /// Without a supervisor: once the two other processes are ready, issue the
    /// start command and start (give it to one of the three, e.g. the last one started).
    #[arg(long)]
    start_now: bool,
    /// Run length, e.g. 40, 40s, 500ms, 10m, 1h (default: the preset's).
    #[arg(long, value_name = "D")]
    duration: Option<String>,
    /// Live statistics (interval .hlog, <role>-snapshot.json) this often, e.g. 1s, 10s
    /// (default: the preset's runtime.hlog_interval_s).
    #[arg(long, value_name = "D")]
    live_interval: Option<String>,
    /// Record every sample this process sends and receives, its rows and
    /// interval statistics into FILE.mcap (opens in Foxglove; `telepass replay`).
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
    /// Hardware in the loop: this side drives its hardware as a device
    /// process (`telepass plant`, or a driver), as `[hardware] wheel` /
    /// `vehicle` = "device" would (set by `telepass run --hil`).
    #[arg(long)]
    hil: bool,
}

/// `telepass plant`: the simulated hardware of one side as a device.
#[derive(Debug, clap::Args)]
pub struct PlantArgs {
    /// Which device: wheel (the master's, with the operator's hand on it) or vehicle.
    #[arg(long, value_name = "wheel|vehicle", value_parser = device_kind)]
    pub role: protocol::DeviceKind,
    #[command(flatten)]
    pub process: ProcessArgs,
}

fn device_kind(s: &str) -> Result<protocol::DeviceKind, String> {
    protocol::DeviceKind::from_name(s)
        .ok_or_else(|| format!("expected wheel or vehicle, got {s:?}"))
}

/// Allocator pool for the loop's remaining small allocations (iceoryx2's
/// one per loan): ≈ 2 MiB, pre-faulted, reserved before mlockall.
fn reserve_pool(role: Role) {
    if let Err(e) = crate::ALLOC.reserve(&rtalloc::PoolConfig::default()) {
        eprintln!("{role}: warning: allocator pool not reserved: {e}");
    }
}

/// `role`: master, slave or shim (the subcommand).
pub fn run(role: Role, args: ProcessArgs) -> Result<ExitCode> {
    reserve_pool(role);
    let mut exp = load_experiment(args.config.as_deref())?;
    if args.hil {
        // As overrides, so the resolved config in the result files and the
        // recording says what ran.
        exp = exp.with_overrides(&[
            ("hardware.wheel".into(), "\"device\"".into()),
            ("hardware.vehicle".into(), "\"device\"".into()),
        ])?;
    }
    if exp.hardware.uses_devices() && exp.scenario != config::ScenarioKind::Vehicle {
        anyhow::bail!(
            "--hil: scenario {} has no hardware seam (its masses are models); use a vehicle config",
            exp.scenario
        );
    }
    let pc = match args.pc {
        None => *exp
            .pc_modes
            .first()
            .context("the preset lists no pc mode")?,
        Some(m) => m,
    };
    let duration_s = match args.duration.as_deref() {
        Some(d) => supervise::parse_duration_s(d)?,
        None => exp.duration_s,
    };
    let namespace = args
        .namespace
        .unwrap_or_else(|| exp.runtime.namespace.clone());
    let result_dir = args
        .result_dir
        .unwrap_or_else(|| exp.output.dir.join("processes"));
    let live_interval_s = match args.live_interval.as_deref() {
        Some(d) => Some(supervise::parse_duration_s(d)?),
        None => None,
    };
    let opts = ProcessOpts {
        live_interval_s,
        run_id: args.run_id,
        incarnation: args.incarnation,
        start_now: args.start_now,
        duration_s,
        alloc: Some(&crate::ALLOC),
        record: args.record,
        ..ProcessOpts::new(pc, namespace, result_dir)
    };
    let outcome = match role {
        Role::Shim => runtime::run_shim(&exp, &opts),
        Role::Wheel => runtime::run_plant(&exp, &opts, protocol::DeviceKind::Wheel),
        Role::Vehicle => runtime::run_plant(&exp, &opts, protocol::DeviceKind::Vehicle),
        side => teleop::with_scenario!(exp.scenario, S => side_process::<S>(&exp, &opts, side)),
    };
    match outcome {
        Ok(r) => {
            print_summary(role, &r, &opts);
            Ok(ExitCode::SUCCESS)
        }
        Err(RuntimeError::Interrupted) => {
            eprintln!("{role}: stopped before the run started");
            Ok(ExitCode::from(130))
        }
        Err(e) => Err(e).with_context(|| format!("{role} process")),
    }
}

/// A master or slave process with the devices of scenario `S`, the
/// config's: the runtime is generic over the device, the choice is made here.
fn side_process<S: teleop::Scenario>(
    exp: &config::Experiment,
    opts: &ProcessOpts,
    role: Role,
) -> Result<ProcessResult, RuntimeError>
where
    S::Master: runtime::device::HardwareIo,
    S::Slave: runtime::device::HardwareIo,
{
    use config::HardwareSource::Device;
    let hw = &exp.hardware;
    let timeout_s = exp.runtime.device_timeout_s;
    let ns = opts.namespace.as_str();
    // Only the vehicle's sides have the hardware seam (config checks it).
    match (role, hw.wheel, hw.vehicle) {
        (Role::Master, Device, _) => runtime::run_side(exp, opts, role, |node| {
            let peak_nm = exp.wheel.motor_torque_limit_nm;
            let wheel = runtime::device::iox_wheel(node, ns, timeout_s, peak_nm)?;
            Ok(teleop::MasterSide::with_hardware(wheel, exp, opts.pc)?)
        }),
        (Role::Master, config::HardwareSource::ModelLate, _) => {
            runtime::run_side(exp, opts, role, |_| {
                let wheel = teleop::hardware::one_cycle_late_sim_wheel(exp)?;
                Ok(teleop::MasterSide::with_hardware(wheel, exp, opts.pc)?)
            })
        }
        (Role::Slave, _, Device) => runtime::run_side(exp, opts, role, |node| {
            let vehicle = runtime::device::iox_vehicle(node, ns, timeout_s)?;
            Ok(teleop::SlaveSide::with_hardware(vehicle, exp, opts.pc)?)
        }),
        (Role::Master, ..) => runtime::run_side(exp, opts, role, |_| Ok(S::master(exp, opts.pc)?)),
        _ => runtime::run_side(exp, opts, role, |_| Ok(S::slave(exp, opts.pc)?)),
    }
}

fn print_summary(role: Role, r: &ProcessResult, opts: &ProcessOpts) {
    let t = &r.loop_timing;
    println!(
        "{}: {} cycles at {:.1} Hz, {} missed, wake-up p99 {:.1} µs max {:.1} µs, stopped by {}",
        role,
        t.cycles,
        t.rate_hz,
        t.missed_deadlines,
        t.wakeup_latency.percentiles_us.p99,
        t.wakeup_latency.percentiles_us.max,
        r.stopped_by.name()
    );
    println!(
        "{}: results in {}",
        role,
        results::result_path(&opts.result_dir, role, opts.incarnation, "json").display()
    );
}
