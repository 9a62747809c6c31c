//! Second pass: value ranges and cross-key rules on the deserialised file,
//! and conversion to the crates' parameter types. Types, enum names and
//! finiteness were already checked by `schema`; the range checks below still
//! reject non-finite values so they stay correct on their own.

use std::path::{Path, PathBuf};

use link::{DelayModel, LinkParams, LossModel, ReorderPolicy};
use plant::{OperatorParams, ReferenceParams, RoadParams, SteeringParams, Waveform, WheelParams};
use ptdpc::{MasterPcParams, SlavePcParams};

use crate::ctx::Ctx;
use crate::error::{ConfigError, io_reason};
use crate::file::{
    Bridge, BridgeSection, DelayName, File, LinkDir, LossName, ReorderName, Tls, WaveformName,
};
use crate::units::ObserverUnits;
use crate::{
    Experiment, MasterForceUnit, Provenance, ScenarioKind, TwoMassPdParams, WallContactParams,
};

type Result<T> = std::result::Result<T, ConfigError>;

impl Ctx<'_> {
    fn positive(&self, key: &str, v: f64) -> Result<f64> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(key, format!("must be > 0 (got {v})")))
        }
    }

    fn non_negative(&self, key: &str, v: f64) -> Result<f64> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(key, format!("must be >= 0 (got {v})")))
        }
    }

    fn finite(&self, key: &str, v: f64) -> Result<f64> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.invalid(key, format!("must be finite (got {v})")))
        }
    }

    fn probability(&self, key: &str, v: f64) -> Result<f64> {
        if (0.0..=1.0).contains(&v) {
            Ok(v)
        } else {
            Err(self.invalid(key, format!("must be in [0, 1] (got {v})")))
        }
    }

    /// Read a trace file named by `key`, relative to `base_dir`, and parse it.
    fn trace<T>(
        &self,
        key: &str,
        name: &str,
        base_dir: &Path,
        parse: fn(&str, &str) -> Result<T>,
    ) -> Result<T> {
        let path = base_dir.join(name);
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(&path)
            .map_err(|e| self.invalid(key, format!("cannot read {shown:?}: {}", io_reason(&e))))?;
        parse(&text, &shown)
    }
}

/// The whole file, section by section in a fixed order (the first error
/// found is the one reported, so the order is part of the behaviour).
pub(crate) fn experiment(
    file: File,
    ctx: &Ctx<'_>,
    base_dir: &Path,
    provenance: Provenance,
) -> Result<Experiment> {
    let f = &file;
    let e = &f.experiment;
    if e.name.trim().is_empty() {
        return Err(ctx.invalid("experiment.name", "must not be empty"));
    }
    let duration_s = ctx.positive("experiment.duration_s", e.duration_s)?;
    // The schema has checked the names (`PcMode::NAMES`) with file:line.
    let pc_modes = e.pc.clone();
    let (master_hz, slave_hz) = rates(f, ctx)?;
    let scenario = f.scenario.kind;
    let two_mass_pd = two_mass_pd(f, ctx)?;
    let wall_contact = wall_contact(f, ctx)?;
    let operator = operator(f, ctx)?;
    let reference = reference(f, ctx, base_dir)?;
    let wheel = wheel(f, ctx)?;
    let steering = steering(f, ctx, slave_hz)?;
    let road = road(f, ctx)?;
    let feedback_gain_nm_per_lbf = ctx.non_negative(
        "coupling.feedback_gain_nm_per_lbf",
        f.coupling.feedback_gain_nm_per_lbf,
    )?;
    let steering_ratio = ctx.positive("coupling.steering_ratio", f.coupling.steering_ratio)?;
    let (master_pc, slave_pc, units) = passivity(f, ctx, feedback_gain_nm_per_lbf)?;
    let link_forward = link_dir(&f.link.forward, "link.forward", ctx, base_dir)?;
    let link_backward = link_dir(&f.link.backward, "link.backward", ctx, base_dir)?;
    realtime(f, ctx, master_hz)?;
    runtime(f, ctx)?;
    if f.output.dir.as_os_str().is_empty() {
        return Err(ctx.invalid("output.dir", "must not be empty"));
    }
    ctx.positive("output.flush_interval_s", f.output.flush_interval_s)?;
    if let Some(addr) = &f.monitor.foxglove
        && let Err(why) = listen_addr(addr)
    {
        return Err(ctx.invalid(
            "monitor.foxglove",
            format!("{why} (expected HOST:PORT or PORT, e.g. \"127.0.0.1:8765\"; got {addr:?})"),
        ));
    }
    hardware(f, ctx, scenario)?;
    deploy_paths(f, ctx)?;
    let bridge = bridge(&f.bridge, ctx, base_dir)?;

    Ok(Experiment {
        origin: ctx.origin.to_string(),
        name: e.name.clone(),
        scenario,
        duration_s,
        seed: e.seed,
        pc_modes,
        master_hz,
        slave_hz,
        operator,
        reference,
        wheel,
        steering,
        road,
        feedback_gain_nm_per_lbf,
        steering_ratio,
        master_pc,
        slave_pc,
        units,
        link_forward,
        link_backward,
        two_mass_pd,
        wall_contact,
        realtime: f.realtime.clone(),
        runtime: f.runtime.clone(),
        output: f.output.clone(),
        monitor: f.monitor.clone(),
        hardware: f.hardware.clone(),
        deploy: f.deploy.clone(),
        bridge,
        provenance: Provenance { file, ..provenance },
    })
}

/// `[rates]`, and the one-period rule of the scenarios that couple both
/// sides every period.
fn rates(f: &File, ctx: &Ctx<'_>) -> Result<(f64, f64)> {
    let master_hz = ctx.positive("rates.master_hz", f.rates.master_hz)?;
    let slave_hz = ctx.positive("rates.slave_hz", f.rates.slave_hz)?;
    if slave_hz > master_hz {
        return Err(ctx.invalid_at(
            &["rates.slave_hz", "rates.master_hz"],
            format!("must be <= rates.master_hz (got {slave_hz} > {master_hz})"),
        ));
    }
    let scenario = f.scenario.kind;
    // The PD coupling (two_mass_pd) and the contact loop (wall_contact)
    // act on both sides every period against the other side's state of
    // the same instant minus the delay: one period for both.
    if scenario != ScenarioKind::Vehicle && slave_hz != master_hz {
        return Err(ctx.invalid_at(
            &["rates.slave_hz", "rates.master_hz", "scenario.kind"],
            format!(
                "must equal rates.master_hz for scenario.kind = \"{scenario}\" (got {slave_hz} != {master_hz})"
            ),
        ));
    }
    Ok((master_hz, slave_hz))
}

fn operator(f: &File, ctx: &Ctx<'_>) -> Result<OperatorParams> {
    let o = &f.operator;
    Ok(OperatorParams {
        kp: ctx.non_negative("operator.kp", o.kp)?,
        ki: ctx.non_negative("operator.ki", o.ki)?,
        kd: ctx.non_negative("operator.kd", o.kd)?,
        torque_limit_nm: ctx.positive("operator.torque_limit_nm", o.torque_limit_nm)?,
        integral_limit_nm: ctx.non_negative("operator.integral_limit_nm", o.integral_limit_nm)?,
    })
}

fn wheel(f: &File, ctx: &Ctx<'_>) -> Result<WheelParams> {
    let w = &f.wheel;
    Ok(WheelParams {
        inertia_kg_m2: ctx.positive("wheel.inertia_kg_m2", w.inertia_kg_m2)?,
        viscous_nm_s_rad: ctx.non_negative("wheel.viscous_nm_s_rad", w.viscous_nm_s_rad)?,
        motor_torque_limit_nm: ctx
            .positive("wheel.motor_torque_limit_nm", w.motor_torque_limit_nm)?,
    })
}

fn steering(f: &File, ctx: &Ctx<'_>, slave_hz: f64) -> Result<SteeringParams> {
    let s = &f.steering;
    let steering = SteeringParams {
        limit_rad: ctx.positive("steering.limit_rad", s.limit_rad)?,
        rate_limit_rad_s: ctx.positive("steering.rate_limit_rad_s", s.rate_limit_rad_s)?,
        time_constant_s: ctx.positive("steering.time_constant_s", s.time_constant_s)?,
        physics_step_s: ctx.positive("steering.physics_step_s", s.physics_step_s)?,
        speed_m_s: ctx.non_negative("steering.speed_m_s", s.speed_m_s)?,
    };
    // `advance` integrates one slave period in physics steps; a step longer
    // than the period would skip the servo dynamics entirely.
    if steering.physics_step_s > 1.0 / slave_hz {
        return Err(ctx.invalid_at(
            &["steering.physics_step_s", "rates.slave_hz"],
            format!(
                "must be <= the slave period 1/rates.slave_hz = {} s (got {})",
                1.0 / slave_hz,
                steering.physics_step_s
            ),
        ));
    }
    Ok(steering)
}

fn road(f: &File, ctx: &Ctx<'_>) -> Result<RoadParams> {
    let r = &f.road;
    Ok(RoadParams {
        stiffness_lbf_rad: ctx.non_negative("road.stiffness_lbf_rad", r.stiffness_lbf_rad)?,
        damping_lbf_s_rad: ctx.non_negative("road.damping_lbf_s_rad", r.damping_lbf_s_rad)?,
        noise_lbf: ctx.non_negative("road.noise_lbf", r.noise_lbf)?,
        range_lbf: ctx.positive("road.range_lbf", r.range_lbf)?,
    })
}

/// `[ptdpc.master]` and `[ptdpc.slave]`, and the units their observers read in.
fn passivity(
    f: &File,
    ctx: &Ctx<'_>,
    feedback_gain_nm_per_lbf: f64,
) -> Result<(MasterPcParams, SlavePcParams, ObserverUnits)> {
    let m = &f.ptdpc.master;
    let master_pc = MasterPcParams {
        b: ctx.positive("ptdpc.master.b", m.b)?,
        min_velocity: ctx.positive("ptdpc.master.min_velocity", m.min_velocity)?,
    };
    // The lbf reading divides the feedback torque by the gain.
    if m.force_unit == MasterForceUnit::LoadCellLbf && feedback_gain_nm_per_lbf == 0.0 {
        return Err(ctx.invalid_at(
            &[
                "coupling.feedback_gain_nm_per_lbf",
                "ptdpc.master.force_unit",
            ],
            "must be > 0 when ptdpc.master.force_unit = \"load_cell_lbf\" (got 0)",
        ));
    }
    let sl = &f.ptdpc.slave;
    let slave_pc = SlavePcParams {
        b: ctx.positive("ptdpc.slave.b", sl.b)?,
        min_force: ctx.positive("ptdpc.slave.min_force", sl.min_force)?,
        v_pc_gain: ctx.finite("ptdpc.slave.v_pc_gain", sl.v_pc_gain)?,
    };
    let units = ObserverUnits {
        master_force: m.force_unit,
        slave_force: sl.force_unit,
        slave_velocity: sl.velocity_unit,
    };
    Ok((master_pc, slave_pc, units))
}

/// `[realtime]`: the cross-key rules (integer ranges, priorities 1..=99 and
/// cores, were checked by the schema).
fn realtime(f: &File, ctx: &Ctx<'_>, master_hz: f64) -> Result<()> {
    let realtime = &f.realtime;
    let lowest = realtime
        .master_priority
        .min(realtime.slave_priority)
        .min(realtime.shim_priority);
    if realtime.writer_priority >= lowest {
        return Err(ctx.invalid(
            "realtime.writer_priority",
            format!(
                "must be below every loop's priority (lowest is {lowest}; got {})",
                realtime.writer_priority
            ),
        ));
    }
    let master_period_us = 1e6 / master_hz;
    if realtime.poll_offset_us as f64 >= master_period_us {
        return Err(ctx.invalid(
            "realtime.poll_offset_us",
            format!(
                "must be below the master period ({master_period_us} µs; got {})",
                realtime.poll_offset_us
            ),
        ));
    }
    Ok(())
}

/// A listening address as written: `PORT`, or `HOST:PORT` with a port
/// number (the host, a name or an address, is resolved when the server
/// binds).
fn listen_addr(text: &str) -> std::result::Result<(), &'static str> {
    let t = text.trim();
    if t.parse::<u16>().is_ok() || t.parse::<std::net::SocketAddr>().is_ok() {
        return Ok(());
    }
    match t.rsplit_once(':') {
        None => Err("no port"),
        Some((host, _)) if host.is_empty() || host.contains(char::is_whitespace) => {
            Err("no host before the port")
        }
        Some((_, port)) => port
            .parse::<u16>()
            .map(|_| ())
            .map_err(|_| "the port is not 0..=65535"),
    }
}

/// `[hardware]`: rates and watchdogs; devices only where the hardware seam
/// is (the vehicle's sides; the other scenarios' masses are their models).
fn hardware(f: &File, ctx: &Ctx<'_>, scenario: crate::ScenarioKind) -> Result<()> {
    let h = &f.hardware;
    ctx.positive("hardware.wheel_hz", h.wheel_hz)?;
    ctx.positive("hardware.vehicle_hz", h.vehicle_hz)?;
    ctx.positive(
        "hardware.wheel_command_timeout_s",
        h.wheel_command_timeout_s,
    )?;
    ctx.positive(
        "hardware.vehicle_command_timeout_s",
        h.vehicle_command_timeout_s,
    )?;
    if h.vehicle == crate::HardwareSource::ModelLate {
        return Err(ctx.invalid(
            "hardware.vehicle",
            "\"model_late\" is the wheel's only (the in-process twin of a wheel plant); use \"model\" or \"device\"".to_string(),
        ));
    }
    if h.wheel == crate::HardwareSource::ModelLate && scenario != crate::ScenarioKind::Vehicle {
        return Err(ctx.invalid(
            "hardware.wheel",
            format!(
                "\"model_late\" needs [scenario] kind = \"vehicle\" (got {:?}: its masses are models)",
                scenario.name()
            ),
        ));
    }
    if h.uses_devices() && scenario != crate::ScenarioKind::Vehicle {
        let key = if h.wheel == crate::HardwareSource::Device {
            "hardware.wheel"
        } else {
            "hardware.vehicle"
        };
        return Err(ctx.invalid(
            key,
            format!(
                "\"device\" needs [scenario] kind = \"vehicle\" (got {:?}: its masses are models)",
                scenario.name()
            ),
        ));
    }
    Ok(())
}

/// `[runtime]`: the namespace, timeouts and intervals.
fn runtime(f: &File, ctx: &Ctx<'_>) -> Result<()> {
    let rt = &f.runtime;
    let ns = &rt.namespace;
    if !namespace_is_valid(ns) {
        return Err(ctx.invalid(
            "runtime.namespace",
            format!("must be 1..=32 characters of [A-Za-z0-9_-] (got {ns:?})"),
        ));
    }
    ctx.positive("runtime.feedback_timeout_s", rt.feedback_timeout_s)?;
    ctx.non_negative("runtime.feedback_ramp_s", rt.feedback_ramp_s)?;
    ctx.positive("runtime.command_timeout_s", rt.command_timeout_s)?;
    ctx.positive("runtime.device_timeout_s", rt.device_timeout_s)?;
    ctx.positive("runtime.heartbeat_hz", rt.heartbeat_hz)?;
    ctx.positive("runtime.hlog_interval_s", rt.hlog_interval_s)?;
    ctx.positive("runtime.stats_interval_s", rt.stats_interval_s)?;
    if rt.stats_interval_s > rt.hlog_interval_s {
        return Err(ctx.invalid(
            "runtime.stats_interval_s",
            format!(
                "must not exceed runtime.hlog_interval_s ({} s; got {})",
                rt.hlog_interval_s, rt.stats_interval_s
            ),
        ));
    }
    ctx.positive("runtime.startup_timeout_s", rt.startup_timeout_s)?;
    Ok(())
}

/// `[deploy]`'s paths: systemd takes absolute paths only, and a unit file
/// is one line per key.
fn deploy_paths(f: &File, ctx: &Ctx<'_>) -> Result<()> {
    let deploy = &f.deploy;
    for (key, path) in [
        ("deploy.binary", &deploy.binary),
        ("deploy.result_dir", &deploy.result_dir),
        ("deploy.log_dir", &deploy.log_dir),
    ] {
        let text = path.to_string_lossy();
        if !path.is_absolute() || text.contains(['\n', '\r', ' ', '"', '\\']) {
            return Err(ctx.invalid(
                key,
                format!("must be an absolute path without spaces or quotes (got {text:?})"),
            ));
        }
    }
    Ok(())
}

fn two_mass_pd(f: &File, ctx: &Ctx<'_>) -> Result<TwoMassPdParams> {
    let t = &f.two_mass_pd;
    let k = |name: &str| format!("two_mass_pd.{name}");
    Ok(TwoMassPdParams {
        mass_kg: ctx.positive(&k("mass_kg"), t.mass_kg)?,
        damping_n_s_m: ctx.non_negative(&k("damping_n_s_m"), t.damping_n_s_m)?,
        kp_n_m: ctx.non_negative(&k("kp_n_m"), t.kp_n_m)?,
        kd_n_s_m: ctx.non_negative(&k("kd_n_s_m"), t.kd_n_s_m)?,
        x0_master_m: ctx.finite(&k("x0_master_m"), t.x0_master_m)?,
        x0_slave_m: ctx.finite(&k("x0_slave_m"), t.x0_slave_m)?,
        v0_master_m_s: ctx.finite(&k("v0_master_m_s"), t.v0_master_m_s)?,
        v0_slave_m_s: ctx.finite(&k("v0_slave_m_s"), t.v0_slave_m_s)?,
        force_limit_n: ctx.positive(&k("force_limit_n"), t.force_limit_n)?,
    })
}

fn wall_contact(f: &File, ctx: &Ctx<'_>) -> Result<WallContactParams> {
    let w = &f.wall_contact;
    let k = |name: &str| format!("wall_contact.{name}");
    Ok(WallContactParams {
        human_stiffness_n_m: ctx.non_negative(&k("human.stiffness_n_m"), w.human.stiffness_n_m)?,
        human_damping_n_s_m: ctx.non_negative(&k("human.damping_n_s_m"), w.human.damping_n_s_m)?,
        human_target_m: ctx.finite(&k("human.target_m"), w.human.target_m)?,
        human_approach_speed_m_s: ctx
            .positive(&k("human.approach_speed_m_s"), w.human.approach_speed_m_s)?,
        master_mass_kg: ctx.positive(&k("master.mass_kg"), w.master.mass_kg)?,
        master_damping_n_s_m: ctx
            .non_negative(&k("master.damping_n_s_m"), w.master.damping_n_s_m)?,
        slave_mass_kg: ctx.positive(&k("slave.mass_kg"), w.slave.mass_kg)?,
        slave_damping_n_s_m: ctx.non_negative(&k("slave.damping_n_s_m"), w.slave.damping_n_s_m)?,
        slave_kp_n_m: ctx.non_negative(&k("slave.kp_n_m"), w.slave.kp_n_m)?,
        slave_kd_n_s_m: ctx.non_negative(&k("slave.kd_n_s_m"), w.slave.kd_n_s_m)?,
        wall_position_m: ctx.finite(&k("wall.position_m"), w.wall.position_m)?,
        wall_stiffness_n_m: ctx.non_negative(&k("wall.stiffness_n_m"), w.wall.stiffness_n_m)?,
        wall_damping_n_s_m: ctx.non_negative(&k("wall.damping_n_s_m"), w.wall.damping_n_s_m)?,
        force_limit_n: ctx.positive(&k("force_limit_n"), w.force_limit_n)?,
    })
}

fn reference(f: &File, ctx: &Ctx<'_>, base_dir: &Path) -> Result<ReferenceParams> {
    let r = &f.reference;
    let amplitude_rad = ctx.non_negative("reference.amplitude_rad", r.amplitude_rad)?;
    let period_s = ctx.positive("reference.period_s", r.period_s)?;
    let waveform = match (r.waveform, &r.trace_file) {
        (WaveformName::Trace, Some(name)) => Waveform::Trace(ctx.trace(
            "reference.trace_file",
            name,
            base_dir,
            crate::trace::parse_reference,
        )?),
        (WaveformName::Trace, None) => {
            return Err(ctx.invalid_at(
                &["reference.trace_file", "reference.waveform"],
                "required when waveform = \"trace\"",
            ));
        }
        (_, Some(_)) => {
            return Err(ctx.invalid(
                "reference.trace_file",
                "only allowed when waveform = \"trace\"",
            ));
        }
        (WaveformName::Triangle, None) => Waveform::Triangle,
        (WaveformName::Sawtooth, None) => Waveform::Sawtooth,
        (WaveformName::Sine, None) => Waveform::Sine,
        (WaveformName::Step, None) => Waveform::Step,
    };
    Ok(ReferenceParams {
        waveform,
        amplitude_rad,
        period_s,
    })
}

fn link_dir(d: &LinkDir, p: &str, ctx: &Ctx<'_>, base_dir: &Path) -> Result<LinkParams> {
    let k = |name: &str| format!("{p}.{name}");
    // Every key is checked whatever the model, so an override switching the
    // model never meets an unchecked value.
    let delay_s = ctx.non_negative(&k("delay_s"), d.delay_s)?;
    let min_s = ctx.non_negative(&k("min_s"), d.min_s)?;
    let max_s = ctx.non_negative(&k("max_s"), d.max_s)?;
    let mean_s = ctx.non_negative(&k("mean_s"), d.mean_s)?;
    let std_s = ctx.non_negative(&k("std_s"), d.std_s)?;
    let correlation = d.correlation;
    if !(0.0..1.0).contains(&correlation) {
        return Err(ctx.invalid(
            &k("correlation"),
            format!("must be in [0, 1) (got {correlation})"),
        ));
    }
    for (name, v) in [
        ("loss_p", d.loss_p),
        ("p_good_to_bad", d.p_good_to_bad),
        ("p_bad_to_good", d.p_bad_to_good),
        ("loss_good", d.loss_good),
        ("loss_bad", d.loss_bad),
    ] {
        ctx.probability(&k(name), v)?;
    }
    let relay_period_s = match d.relay_period_s {
        Some(v) => Some(ctx.positive(&k("relay_period_s"), v)?),
        None => None,
    };

    let delay = match (d.delay, &d.trace_file) {
        (DelayName::Trace, Some(name)) => DelayModel::Trace {
            delays_s: ctx.trace(&k("trace_file"), name, base_dir, crate::trace::parse_delays)?,
            repeat: d.trace_repeat,
        },
        (DelayName::Trace, None) => {
            return Err(ctx.invalid_at(
                &[k("trace_file").as_str(), k("delay").as_str()],
                "required when delay = \"trace\"",
            ));
        }
        (_, Some(_)) => {
            return Err(ctx.invalid(&k("trace_file"), "only allowed when delay = \"trace\""));
        }
        (DelayName::Constant, None) => DelayModel::Constant { delay_s },
        (DelayName::Uniform, None) => {
            if min_s > max_s {
                return Err(ctx.invalid_at(
                    &[k("min_s").as_str(), k("max_s").as_str()],
                    format!("must be <= {p}.max_s (got {min_s} > {max_s})"),
                ));
            }
            DelayModel::Uniform {
                min_s,
                max_s,
                correlation,
            }
        }
        (DelayName::Normal, None) => DelayModel::Normal {
            mean_s,
            std_s,
            min_s,
            correlation,
        },
    };
    let loss = match d.loss {
        LossName::None => LossModel::None,
        LossName::Bernoulli => LossModel::Bernoulli { p: d.loss_p },
        LossName::GilbertElliott => LossModel::GilbertElliott {
            p_good_to_bad: d.p_good_to_bad,
            p_bad_to_good: d.p_bad_to_good,
            loss_good: d.loss_good,
            loss_bad: d.loss_bad,
        },
    };
    let reorder = match d.reorder {
        ReorderName::DeliverAll => ReorderPolicy::DeliverAll,
        ReorderName::DropLate => ReorderPolicy::DropLate,
        ReorderName::Fifo => ReorderPolicy::Fifo,
    };
    Ok(LinkParams {
        delay,
        loss,
        relay_period_s,
        reorder,
        capacity: d.capacity,
    })
}

/// `[bridge]`: the three TLS files come together or not at all, each
/// readable; a relative path is relative to the config's folder.
fn bridge(b: &BridgeSection, ctx: &Ctx<'_>, base_dir: &Path) -> Result<Bridge> {
    let status_interval_s = ctx.positive("bridge.status_interval_s", b.status_interval_s)?;
    let named = [
        ("bridge.tls_root_ca", &b.tls_root_ca),
        ("bridge.tls_cert", &b.tls_cert),
        ("bridge.tls_key", &b.tls_key),
    ];
    let given = named.iter().filter(|(_, v)| v.is_some()).count();
    if given != 0 && given != named.len() {
        let (missing, _) = named
            .iter()
            .find(|(_, v)| v.is_none())
            .copied()
            .unwrap_or(named[0]);
        let (present, _) = named
            .iter()
            .find(|(_, v)| v.is_some())
            .copied()
            .unwrap_or(named[0]);
        return Err(ctx.invalid_at(
            &[missing, present],
            "mutual TLS needs bridge.tls_root_ca, bridge.tls_cert and bridge.tls_key together",
        ));
    }
    let mut paths = Vec::new();
    for (key, value) in named {
        if let Some(name) = value {
            let path = base_dir.join(name);
            std::fs::File::open(&path).map_err(|e| {
                ctx.invalid(
                    key,
                    format!(
                        "cannot read {:?}: {}",
                        path.display().to_string(),
                        io_reason(&e)
                    ),
                )
            })?;
            paths.push(path);
        }
    }
    let tls = match <[PathBuf; 3]>::try_from(paths) {
        Ok([root_ca, cert, key]) => Some(Tls { root_ca, cert, key }),
        Err(_) => None,
    };
    Ok(Bridge {
        tls,
        poll_us: b.poll_us,
        status_interval_s,
        core: b.core,
        nice: b.nice,
    })
}

/// Whether `ns` can name a deployment: it becomes part of iceoryx2 service
/// names and shared-memory file names, so 1..=32 of `[A-Za-z0-9_-]`.
pub fn namespace_is_valid(ns: &str) -> bool {
    (1..=32).contains(&ns.len())
        && ns
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}
