//! A lab's own haptic wheel compiled into the master: implement
//! `teleop::hardware::WheelHardware` on the lab's driver, check it with
//! the conformance suite, and run it as the master process of a
//! deployment (shim and slave are the usual `telepass` processes). No
//! device protocol: the wheel is read and driven inside the master's step,
//! on its real-time thread, so its I/O calls must not block (see
//! docs/hardware.md for the alternative, a driver process of its own).
//!
//! ```sh
//! cargo build --example lab_wheel
//! target/debug/examples/lab_wheel --conformance          # the suite on LabWheel
//! telepass shim  --config C --namespace NS &
//! telepass slave --config C --namespace NS &
//! target/debug/examples/lab_wheel --config C --namespace NS --result-dir DIR --start-now
//! ```
//!
//! Its "driver" is a stand-in (`Drive`): a 4096-count encoder and a
//! torque command on a simulated rotor. A lab replaces `Drive`'s two
//! methods with its I/O and keeps the rest.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use config::Experiment;
use protocol::Role;
use ptdpc::PcMode;
use runtime::ProcessOpts;
use teleop::MasterSide;
use teleop::hardware::conformance::{WheelSpec, wheel_suite};
use teleop::hardware::{WheelHardware, WheelReading};

/// Encoder counts per turn.
const COUNTS: f64 = 4096.0;

/// SIMULATED I/O: the lab's encoder and motor drive go here.
#[derive(Debug)]
struct Drive {
    /// The stand-in rotor (what the real wheel is).
    x_rad: f64,
    v_rad_s: f64,
    inertia_kg_m2: f64,
    viscous_nm_s_rad: f64,
    torque_nm: f64,
}

impl Drive {
    /// LAB I/O: read the encoder (counts).
    fn encoder_counts(&self) -> i64 {
        (self.x_rad / std::f64::consts::TAU * COUNTS).round() as i64
    }

    /// LAB I/O: command the drive's torque for the next period (the
    /// stand-in integrates its rotor over it).
    fn command_torque(&mut self, nm: f64, dt_s: f64) {
        self.torque_nm = nm;
        let a = (-nm - self.viscous_nm_s_rad * self.v_rad_s) / self.inertia_kg_m2;
        self.v_rad_s += a * dt_s;
        self.x_rad += self.v_rad_s * dt_s;
    }
}

/// The wheel as the master sees it: angle from the encoder, velocity by
/// differencing it, the motor limited and never given a non-finite torque.
#[derive(Debug)]
struct LabWheel {
    drive: Drive,
    limit_nm: f64,
    last_rad: Option<f64>,
}

impl LabWheel {
    fn new(exp: &Experiment) -> Self {
        Self {
            drive: Drive {
                x_rad: 0.0,
                v_rad_s: 0.0,
                inertia_kg_m2: exp.wheel.inertia_kg_m2,
                viscous_nm_s_rad: exp.wheel.viscous_nm_s_rad,
                torque_nm: 0.0,
            },
            limit_nm: exp.wheel.motor_torque_limit_nm,
            last_rad: None,
        }
    }
}

impl WheelHardware for LabWheel {
    fn read(&mut self, _t_s: f64, dt_s: f64) -> Option<WheelReading> {
        let x_rad = self.drive.encoder_counts() as f64 / COUNTS * std::f64::consts::TAU;
        let v_rad_s = match self.last_rad {
            Some(last) if dt_s > 0.0 => (x_rad - last) / dt_s,
            _ => 0.0,
        };
        self.last_rad = Some(x_rad);
        // No rim torque sensor on this wheel.
        Some(WheelReading {
            x_rad,
            v_rad_s,
            human_torque_nm: None,
        })
    }

    fn write(&mut self, motor_torque_nm: f64, dt_s: f64) -> f64 {
        // No torque for a non-finite command, the peak beyond it.
        let nm = teleop::hardware::limited(motor_torque_nm, self.limit_nm);
        self.drive.command_torque(nm, dt_s);
        nm
    }
}

/// In process: nothing to connect, activate or account for (the runtime's
/// defaults).
impl runtime::device::HardwareIo for LabWheel {}

/// `--name VALUE` of the command line.
fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() -> Result<ExitCode> {
    let args: Vec<String> = std::env::args().collect();
    let exp = match arg(&args, "--config") {
        Some(path) => Experiment::load(PathBuf::from(&path).as_path())
            .with_context(|| format!("loading {path}"))?,
        None => Experiment::embedded_default()?,
    };
    if args.iter().any(|a| a == "--conformance") {
        // Panics with what it read if LabWheel breaks the contract.
        let spec = WheelSpec {
            dt_s: exp.master_dt_s(),
            torque_limit_nm: exp.wheel.motor_torque_limit_nm,
        };
        wheel_suite(|| LabWheel::new(&exp), &spec);
        println!("lab_wheel: conforms");
        return Ok(ExitCode::SUCCESS);
    }
    let namespace = arg(&args, "--namespace").unwrap_or_else(|| exp.runtime.namespace.clone());
    let Some(result_dir) = arg(&args, "--result-dir") else {
        bail!("--result-dir DIR is required (where master-0.json goes)");
    };
    let pc = PcMode::Ptdpc;
    let opts = ProcessOpts {
        start_now: args.iter().any(|a| a == "--start-now"),
        duration_s: exp.duration_s,
        ..ProcessOpts::new(pc, namespace, result_dir)
    };
    let result = runtime::run_side(&exp, &opts, Role::Master, |_| {
        Ok(MasterSide::with_hardware(LabWheel::new(&exp), &exp, pc)?)
    })?;
    println!(
        "lab_wheel: {} cycles, {} missed",
        result.loop_timing.cycles, result.loop_timing.missed_deadlines
    );
    Ok(ExitCode::SUCCESS)
}
