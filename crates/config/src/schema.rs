//! The key tree of an experiment file, and the first pass over a parsed
//! table: unknown keys, wrong types, enum names, integer ranges and finite
//! floats, each reported with its key and line. Integers written for float
//! keys (`duration_s = 40`) are widened here so serde accepts them.

use toml::{Table, Value};

use crate::ctx::Ctx;
use crate::error::{ConfigError, one_line, override_at};

#[derive(Debug, Clone, Copy)]
pub(crate) enum Kind {
    /// A finite number; integers are accepted and widened.
    Float,
    Int {
        min: i64,
        max: i64,
    },
    Bool,
    Str,
    Enum(&'static [&'static str]),
    /// A non-empty array of distinct names from the list.
    EnumList(&'static [&'static str]),
}

#[derive(Debug, Clone, Copy)]
pub(crate) enum Node {
    Table(&'static [(&'static str, Node)]),
    Leaf(Kind),
    /// A leaf whose absence means "off"; an override value `none` removes it.
    Optional(Kind),
}

use Kind::*;
use Node::{Leaf, Optional};

const PC_MODES: &[&str] = ptdpc::PcMode::NAMES;
const WAVEFORMS: &[&str] = &["triangle", "sawtooth", "sine", "step", "trace"];
const DELAYS: &[&str] = &["constant", "uniform", "normal", "trace"];
const LOSSES: &[&str] = &["none", "bernoulli", "gilbert_elliott"];
const REORDERS: &[&str] = &["deliver_all", "drop_late", "fifo"];
const MASTER_FORCE_UNITS: &[&str] = &["load_cell_lbf", "feedback_nm"];
const SLAVE_FORCE_UNITS: &[&str] = &["lbf", "newton"];
const SLAVE_VELOCITY_UNITS: &[&str] = &["deg_s", "rad_s"];
const OVERRUN_POLICIES: &[&str] = &["skip", "catch_up"];
const RESTART_POLICIES: &[&str] = &["never", "on_failure"];
const SCENARIOS: &[&str] = crate::ScenarioKind::NAMES;
const SHIM_PLACEMENTS: &[&str] = crate::ShimPlacement::NAMES;
const HARDWARE_SOURCES: &[&str] = crate::HardwareSource::NAMES;

const PRIORITY: Kind = Int { min: 1, max: 99 };
const CORE: Kind = Int { min: 0, max: 4095 };
/// Samples in flight are pre-allocated; a million is far beyond any real
/// link and keeps a typo from reserving gigabytes.
const CAPACITY: Kind = Int {
    min: 1,
    max: 1 << 20,
};

const LINK_DIR: &[(&str, Node)] = &[
    ("delay", Leaf(Enum(DELAYS))),
    ("delay_s", Leaf(Float)),
    ("min_s", Leaf(Float)),
    ("max_s", Leaf(Float)),
    ("mean_s", Leaf(Float)),
    ("std_s", Leaf(Float)),
    ("correlation", Leaf(Float)),
    ("trace_file", Optional(Str)),
    ("trace_repeat", Leaf(Bool)),
    ("loss", Leaf(Enum(LOSSES))),
    ("loss_p", Leaf(Float)),
    ("p_good_to_bad", Leaf(Float)),
    ("p_bad_to_good", Leaf(Float)),
    ("loss_good", Leaf(Float)),
    ("loss_bad", Leaf(Float)),
    ("relay_period_s", Optional(Float)),
    ("reorder", Leaf(Enum(REORDERS))),
    ("capacity", Leaf(CAPACITY)),
];

pub(crate) const ROOT: &[(&str, Node)] = &[
    (
        "experiment",
        Node::Table(&[
            ("name", Leaf(Str)),
            ("duration_s", Leaf(Float)),
            (
                "seed",
                Leaf(Int {
                    min: 0,
                    max: i64::MAX,
                }),
            ),
            ("pc", Leaf(EnumList(PC_MODES))),
        ]),
    ),
    ("scenario", Node::Table(&[("kind", Leaf(Enum(SCENARIOS)))])),
    (
        "rates",
        Node::Table(&[("master_hz", Leaf(Float)), ("slave_hz", Leaf(Float))]),
    ),
    (
        "operator",
        Node::Table(&[
            ("kp", Leaf(Float)),
            ("ki", Leaf(Float)),
            ("kd", Leaf(Float)),
            ("torque_limit_nm", Leaf(Float)),
            ("integral_limit_nm", Leaf(Float)),
        ]),
    ),
    (
        "reference",
        Node::Table(&[
            ("waveform", Leaf(Enum(WAVEFORMS))),
            ("amplitude_rad", Leaf(Float)),
            ("period_s", Leaf(Float)),
            ("trace_file", Optional(Str)),
        ]),
    ),
    (
        "wheel",
        Node::Table(&[
            ("inertia_kg_m2", Leaf(Float)),
            ("viscous_nm_s_rad", Leaf(Float)),
            ("motor_torque_limit_nm", Leaf(Float)),
        ]),
    ),
    (
        "steering",
        Node::Table(&[
            ("limit_rad", Leaf(Float)),
            ("rate_limit_rad_s", Leaf(Float)),
            ("time_constant_s", Leaf(Float)),
            ("physics_step_s", Leaf(Float)),
            ("speed_m_s", Leaf(Float)),
        ]),
    ),
    (
        "road",
        Node::Table(&[
            ("stiffness_lbf_rad", Leaf(Float)),
            ("damping_lbf_s_rad", Leaf(Float)),
            ("noise_lbf", Leaf(Float)),
            ("range_lbf", Leaf(Float)),
        ]),
    ),
    (
        "coupling",
        Node::Table(&[
            ("feedback_gain_nm_per_lbf", Leaf(Float)),
            ("steering_ratio", Leaf(Float)),
        ]),
    ),
    (
        "ptdpc",
        Node::Table(&[
            (
                "master",
                Node::Table(&[
                    ("b", Leaf(Float)),
                    ("min_velocity", Leaf(Float)),
                    ("force_unit", Leaf(Enum(MASTER_FORCE_UNITS))),
                ]),
            ),
            (
                "slave",
                Node::Table(&[
                    ("b", Leaf(Float)),
                    ("min_force", Leaf(Float)),
                    ("v_pc_gain", Leaf(Float)),
                    ("force_unit", Leaf(Enum(SLAVE_FORCE_UNITS))),
                    ("velocity_unit", Leaf(Enum(SLAVE_VELOCITY_UNITS))),
                ]),
            ),
        ]),
    ),
    (
        "link",
        Node::Table(&[
            ("forward", Node::Table(LINK_DIR)),
            ("backward", Node::Table(LINK_DIR)),
        ]),
    ),
    (
        "realtime",
        Node::Table(&[
            ("master_core", Optional(CORE)),
            ("slave_core", Optional(CORE)),
            ("shim_core", Optional(CORE)),
            ("writer_core", Optional(CORE)),
            ("master_priority", Leaf(PRIORITY)),
            ("slave_priority", Leaf(PRIORITY)),
            ("shim_priority", Leaf(PRIORITY)),
            ("writer_priority", Leaf(Int { min: 0, max: 98 })),
            (
                "slave_poll_us",
                Leaf(Int {
                    min: 10,
                    max: 10_000_000,
                }),
            ),
            (
                "shim_poll_us",
                Leaf(Int {
                    min: 10,
                    max: 10_000_000,
                }),
            ),
            (
                "poll_offset_us",
                Leaf(Int {
                    min: 0,
                    max: 10_000_000,
                }),
            ),
            (
                "cpu_dma_latency_us",
                Leaf(Int {
                    min: -1,
                    max: 10_000_000,
                }),
            ),
            ("mlockall", Leaf(Bool)),
            ("overrun_policy", Leaf(Enum(OVERRUN_POLICIES))),
            (
                "prefault_stack_kib",
                Leaf(Int {
                    min: 0,
                    max: 1 << 20,
                }),
            ),
        ]),
    ),
    (
        "runtime",
        Node::Table(&[
            ("namespace", Leaf(Str)),
            ("feedback_timeout_s", Leaf(Float)),
            ("feedback_ramp_s", Leaf(Float)),
            ("command_timeout_s", Leaf(Float)),
            ("restart", Leaf(Enum(RESTART_POLICIES))),
            ("recovery_samples", Leaf(Int { min: 1, max: 1000 })),
            ("max_restarts", Leaf(Int { min: 0, max: 1000 })),
            ("heartbeat_hz", Leaf(Float)),
            ("hlog_interval_s", Leaf(Float)),
            ("stats_interval_s", Leaf(Float)),
            ("startup_timeout_s", Leaf(Float)),
            ("device_timeout_s", Leaf(Float)),
        ]),
    ),
    (
        "output",
        Node::Table(&[
            ("dir", Leaf(Str)),
            ("telemetry", Leaf(Bool)),
            ("flush_interval_s", Leaf(Float)),
            ("plots", Leaf(Bool)),
        ]),
    ),
    ("monitor", Node::Table(&[("foxglove", Leaf(Str))])),
    (
        "hardware",
        Node::Table(&[
            ("wheel", Leaf(Enum(HARDWARE_SOURCES))),
            ("vehicle", Leaf(Enum(HARDWARE_SOURCES))),
            ("wheel_hz", Leaf(Float)),
            ("vehicle_hz", Leaf(Float)),
            (
                "phase_us",
                Leaf(Int {
                    min: 0,
                    max: 10_000_000,
                }),
            ),
            ("wheel_core", Optional(CORE)),
            ("vehicle_core", Optional(CORE)),
            ("plant_priority", Leaf(PRIORITY)),
            ("wheel_command_timeout_s", Leaf(Float)),
            ("vehicle_command_timeout_s", Leaf(Float)),
        ]),
    ),
    (
        "two_mass_pd",
        Node::Table(&[
            ("mass_kg", Leaf(Float)),
            ("damping_n_s_m", Leaf(Float)),
            ("kp_n_m", Leaf(Float)),
            ("kd_n_s_m", Leaf(Float)),
            ("x0_master_m", Leaf(Float)),
            ("x0_slave_m", Leaf(Float)),
            ("v0_master_m_s", Leaf(Float)),
            ("v0_slave_m_s", Leaf(Float)),
            ("force_limit_n", Leaf(Float)),
        ]),
    ),
    (
        "wall_contact",
        Node::Table(&[
            ("force_limit_n", Leaf(Float)),
            (
                "human",
                Node::Table(&[
                    ("stiffness_n_m", Leaf(Float)),
                    ("damping_n_s_m", Leaf(Float)),
                    ("target_m", Leaf(Float)),
                    ("approach_speed_m_s", Leaf(Float)),
                ]),
            ),
            (
                "master",
                Node::Table(&[("mass_kg", Leaf(Float)), ("damping_n_s_m", Leaf(Float))]),
            ),
            (
                "slave",
                Node::Table(&[
                    ("mass_kg", Leaf(Float)),
                    ("damping_n_s_m", Leaf(Float)),
                    ("kp_n_m", Leaf(Float)),
                    ("kd_n_s_m", Leaf(Float)),
                ]),
            ),
            (
                "wall",
                Node::Table(&[
                    ("position_m", Leaf(Float)),
                    ("stiffness_n_m", Leaf(Float)),
                    ("damping_n_s_m", Leaf(Float)),
                ]),
            ),
        ]),
    ),
    (
        "deploy",
        Node::Table(&[
            ("shim", Leaf(Enum(SHIM_PLACEMENTS))),
            ("bridged", Leaf(Bool)),
            ("binary", Leaf(Str)),
            ("result_dir", Leaf(Str)),
            ("log_dir", Leaf(Str)),
        ]),
    ),
    (
        "bridge",
        Node::Table(&[
            ("tls_root_ca", Optional(Str)),
            ("tls_cert", Optional(Str)),
            ("tls_key", Optional(Str)),
            (
                "poll_us",
                Leaf(Int {
                    min: 10,
                    max: 1_000_000,
                }),
            ),
            ("status_interval_s", Leaf(Float)),
            ("core", Optional(CORE)),
            ("nice", Leaf(Int { min: -20, max: 19 })),
        ]),
    ),
];

fn table_name(path: &str) -> String {
    if path.is_empty() {
        "the top level".to_string()
    } else {
        format!("[{path}]")
    }
}

fn key_names(entries: &[(&str, Node)]) -> String {
    entries
        .iter()
        .map(|(k, _)| *k)
        .collect::<Vec<_>>()
        .join(", ")
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// A value as it appears in a message: type and (shortened) text.
fn describe(v: &Value) -> String {
    let text = match v {
        Value::Table(_) => return "a table".to_string(),
        Value::Array(_) => return "an array".to_string(),
        other => other.to_string(),
    };
    let mut short: String = text.chars().take(40).collect();
    if short.len() < text.len() {
        short.push('…');
    }
    format!("{} {}", v.type_str(), one_line(&short))
}

/// Check `table` against the schema, widening integer floats in place.
pub(crate) fn check(table: &mut Table, ctx: &Ctx<'_>) -> Result<(), ConfigError> {
    check_table(table, ROOT, "", ctx)
}

fn check_table(
    table: &mut Table,
    entries: &[(&str, Node)],
    prefix: &str,
    ctx: &Ctx<'_>,
) -> Result<(), ConfigError> {
    // Report problems in file order, not the table's sorted order.
    let mut keys: Vec<String> = table.keys().cloned().collect();
    keys.sort_by_key(|k| ctx.key_offset(&join(prefix, k)));
    for key in keys {
        let path = join(prefix, &key);
        let Some((_, node)) = entries.iter().find(|(k, _)| *k == key) else {
            return Err(ConfigError::UnknownKey {
                at: ctx.locate_key(&path),
                key: one_line(&key),
                table: table_name(prefix),
                expected: key_names(entries),
            });
        };
        let Some(value) = table.get_mut(&key) else {
            continue;
        };
        match (node, value) {
            (Node::Table(children), Value::Table(sub)) => check_table(sub, children, &path, ctx)?,
            (Node::Table(_), other) => {
                return Err(
                    ctx.invalid(&path, format!("expected a table, got {}", describe(other)))
                );
            }
            (Leaf(kind) | Optional(kind), v) => check_leaf(*kind, v, &path, ctx)?,
        }
    }
    Ok(())
}

fn check_leaf(kind: Kind, v: &mut Value, path: &str, ctx: &Ctx<'_>) -> Result<(), ConfigError> {
    let wrong = |expected: &str, v: &Value| {
        ctx.invalid(path, format!("expected {expected}, got {}", describe(v)))
    };
    match (kind, &*v) {
        (Float, Value::Integer(i)) => *v = Value::Float(*i as f64),
        (Float, Value::Float(f)) if f.is_finite() => {}
        (Float, Value::Float(f)) => {
            return Err(ctx.invalid(path, format!("must be a finite number (got {f})")));
        }
        (Float, other) => return Err(wrong("a number", other)),
        (Int { min, max }, Value::Integer(i)) => {
            if !(min..=max).contains(i) {
                return Err(ctx.invalid(path, format!("must be in {min}..={max} (got {i})")));
            }
        }
        (Int { .. }, other) => return Err(wrong("an integer", other)),
        (Bool, Value::Boolean(_)) | (Str, Value::String(_)) => {}
        (Bool, other) => return Err(wrong("true or false", other)),
        (Str, other) => return Err(wrong("a string", other)),
        (Enum(names), Value::String(s)) => check_name(names, s, path, ctx)?,
        (Enum(names), other) => {
            return Err(wrong(&format!("one of {}", names.join(", ")), other));
        }
        (EnumList(names), Value::Array(items)) => {
            if items.is_empty() {
                return Err(ctx.invalid(
                    path,
                    format!("must list at least one of {}", names.join(", ")),
                ));
            }
            let mut seen: Vec<&str> = Vec::new();
            for item in items {
                let Value::String(s) = item else {
                    return Err(wrong("an array of strings", item));
                };
                check_name(names, s, path, ctx)?;
                if seen.contains(&s.as_str()) {
                    return Err(ctx.invalid(path, format!("\"{s}\" is listed twice")));
                }
                seen.push(s);
            }
        }
        (EnumList(names), other) => {
            return Err(wrong(&format!("an array of {}", names.join(", ")), other));
        }
    }
    Ok(())
}

fn check_name(names: &[&str], s: &str, path: &str, ctx: &Ctx<'_>) -> Result<(), ConfigError> {
    if names.contains(&s) {
        Ok(())
    } else {
        Err(ctx.invalid(
            path,
            format!(
                "expected one of {} (got \"{}\")",
                names.join(", "),
                one_line(s)
            ),
        ))
    }
}

/// The schema node at a dotted override key, or the error naming the first
/// segment that is not a key.
pub(crate) fn lookup(path: &str, value: &str) -> Result<Node, ConfigError> {
    let at = || override_at(path, value);
    let mut entries = ROOT;
    let mut prefix = String::new();
    let mut segments = path.split('.').peekable();
    while let Some(seg) = segments.next() {
        let Some((_, node)) = entries.iter().find(|(k, _)| *k == seg) else {
            return Err(ConfigError::UnknownKey {
                at: at(),
                key: one_line(seg),
                table: table_name(&prefix),
                expected: key_names(entries),
            });
        };
        let last = segments.peek().is_none();
        match (node, last) {
            (Node::Table(children), false) => entries = children,
            (Node::Table(children), true) => {
                return Err(ConfigError::Invalid {
                    at: at(),
                    key: one_line(path),
                    reason: format!("is a table; set one of its keys: {}", key_names(children)),
                });
            }
            (leaf, true) => return Ok(*leaf),
            (_, false) => {
                return Err(ConfigError::Invalid {
                    at: at(),
                    key: one_line(path),
                    reason: format!("{} is a value, not a table", join(&prefix, seg)),
                });
            }
        }
        prefix = join(&prefix, seg);
    }
    // `split` yields at least one segment, so the loop always returns.
    Err(ConfigError::Invalid {
        at: at(),
        key: String::new(),
        reason: "empty key".to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::file::File;

    /// Every key of every table, as the schema sees it.
    fn schema_keys(entries: &[(&str, Node)], prefix: &str, out: &mut Vec<String>) {
        for (k, node) in entries {
            let path = join(prefix, k);
            match node {
                Node::Table(children) => schema_keys(children, &path, out),
                _ => out.push(path),
            }
        }
    }

    fn value_keys(table: &Table, prefix: &str, out: &mut Vec<String>) {
        for (k, v) in table {
            let path = join(prefix, k);
            match v {
                Value::Table(t) => value_keys(t, &path, out),
                _ => out.push(path),
            }
        }
    }

    #[test]
    fn schema_matches_the_file_structs() {
        let mut file = File::default();
        // Fill the optional keys so they serialise too.
        file.reference.trace_file = Some("r.csv".into());
        for dir in [&mut file.link.forward, &mut file.link.backward] {
            dir.trace_file = Some("d.csv".into());
            dir.relay_period_s = Some(0.1);
        }
        file.realtime.master_core = Some(0);
        file.realtime.slave_core = Some(0);
        file.realtime.shim_core = Some(0);
        file.realtime.writer_core = Some(0);
        file.bridge.tls_root_ca = Some("ca.pem".into());
        file.bridge.tls_cert = Some("c.pem".into());
        file.bridge.tls_key = Some("k.pem".into());
        file.bridge.core = Some(0);
        file.monitor.foxglove = Some("8765".into());
        file.hardware.wheel_core = Some(0);
        file.hardware.vehicle_core = Some(0);
        let table = Table::try_from(&file).unwrap();
        let mut from_file = Vec::new();
        value_keys(&table, "", &mut from_file);
        let mut from_schema = Vec::new();
        schema_keys(ROOT, "", &mut from_schema);
        from_file.sort();
        from_schema.sort();
        assert_eq!(from_file, from_schema);
    }

    #[test]
    fn enum_names_deserialise() {
        fn all<T: for<'de> serde::Deserialize<'de>>(names: &[&str]) {
            for n in names {
                assert!(Value::String(n.to_string()).try_into::<T>().is_ok(), "{n}");
            }
        }
        all::<crate::file::WaveformName>(WAVEFORMS);
        all::<crate::file::DelayName>(DELAYS);
        all::<crate::file::LossName>(LOSSES);
        all::<crate::file::ReorderName>(REORDERS);
        all::<crate::MasterForceUnit>(MASTER_FORCE_UNITS);
        all::<crate::SlaveForceUnit>(SLAVE_FORCE_UNITS);
        all::<crate::SlaveVelocityUnit>(SLAVE_VELOCITY_UNITS);
        all::<crate::OverrunPolicy>(OVERRUN_POLICIES);
        all::<crate::RestartPolicy>(RESTART_POLICIES);
        all::<crate::ScenarioKind>(SCENARIOS);
        all::<crate::ShimPlacement>(SHIM_PLACEMENTS);
        all::<crate::HardwareSource>(HARDWARE_SOURCES);
        all::<ptdpc::PcMode>(PC_MODES);
    }

    #[test]
    fn override_lookup_names_the_bad_segment() {
        assert!(matches!(
            lookup("link.forward.delay_s", "1"),
            Ok(Leaf(Float))
        ));
        assert!(matches!(
            lookup("realtime.master_core", "1"),
            Ok(Optional(_))
        ));
        let e = lookup("link.sideways.delay_s", "1")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "override link.sideways.delay_s=1: unknown key `sideways` in [link]; expected one of forward, backward"
        );
        let e = lookup("rates", "1").unwrap_err().to_string();
        assert!(e.contains("is a table"), "{e}");
        let e = lookup("rates.master_hz.x", "1").unwrap_err().to_string();
        assert!(e.contains("rates.master_hz is a value"), "{e}");
        let e = lookup("", "1").unwrap_err().to_string();
        assert!(e.contains("unknown key `` in the top level"), "{e}");
    }
}
