//! The channels a run's messages travel on, wherever they go: the MCAP
//! recorder ([`crate::Recorder`]) and the live Foxglove server
//! (`crates/viewer`) both take their topics, schemas and JSON from here, so
//! a layout that opens a recording opens a live run too.
//!
//! Every message is JSON, every schema a JSON Schema (draft 2020-12).

use protocol::{
    AnySample, CommandSample, FeedbackSample, Hop, Role, StatsSample, StatusSample, json_schema,
};
use ptdpc::PcMode;
use serde::Serialize;
use serde_json::{Map, Value, json};
use telemetry::tap::TapEnd;

/// The resolved config, live (a recording holds it as an attachment).
pub const CONFIG_TOPIC: &str = "/config";
pub const STATS_SCHEMA: &str = "telepass.StatsSample";
pub const STATUS_SCHEMA: &str = "telepass.StatusSample";
pub const CONFIG_SCHEMA: &str = "telepass.config";

pub fn sample_topic(mode: PcMode, hop: Hop, end: TapEnd) -> String {
    format!("/{mode}/{}/{}", hop.name(), end.name())
}

pub fn rows_topic(mode: PcMode, role: Role) -> String {
    format!("/{mode}/{}/rows", role.name())
}

pub fn stats_topic(mode: PcMode, role: Role) -> String {
    format!("/{mode}/{}/stats", role.name())
}

/// Heartbeats, live only: a heartbeat names no mode (the supervisor's and
/// a bridge's belong to none).
pub fn status_topic(role: Role) -> String {
    format!("/status/{}", role.name())
}

/// The name of a row channel's schema.
pub fn row_schema_name(role: Role) -> String {
    format!("telepass.{}.row", role.name())
}

/// A JSON Schema of what `value` serialises to (rows: numbers and integers).
pub fn schema_of_value(title: &str, value: &Value) -> Value {
    let props: Map<String, Value> = value
        .as_object()
        .map(|o| {
            o.iter()
                .map(|(k, v)| {
                    let ty = match v {
                        Value::Number(n) if n.is_f64() => "number",
                        Value::Number(_) => "integer",
                        Value::Bool(_) => "boolean",
                        Value::String(_) => "string",
                        _ => "number",
                    };
                    (k.clone(), json!({ "type": ty }))
                })
                .collect()
        })
        .unwrap_or_default();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": props,
    })
}

/// The sample's schema plus what its receiver adds.
fn received_schema(mut sent: Value) -> Value {
    if let Some(p) = sent.get_mut("properties").and_then(Value::as_object_mut) {
        p.insert(
            "rx_ns".into(),
            json!({"type": "integer", "description": "receive time, CLOCK_MONOTONIC [ns]"}),
        );
        p.insert(
            "accepted".into(),
            json!({"type": "boolean", "description": "passed validation (only accepted samples reach the device)"}),
        );
    }
    sent
}

/// The schema name and schema of a sample channel: the hop's sample type
/// at `end`.
pub fn sample_schema(hop: Hop, end: TapEnd) -> (String, Value) {
    let (base, schema): (&str, fn() -> Value) = if hop.is_command() {
        ("telepass.CommandSample", json_schema::<CommandSample>)
    } else {
        ("telepass.FeedbackSample", json_schema::<FeedbackSample>)
    };
    match end {
        TapEnd::Sent => (base.to_string(), schema()),
        TapEnd::Received => (format!("{base}.received"), received_schema(schema())),
    }
}

/// A tapped sample's message: its fields, and at the receiving end the
/// receive time and whether it was accepted.
pub fn sample_json(sample: &AnySample, end: TapEnd, t_ns: u64, accepted: bool) -> Value {
    let mut v = match sample {
        AnySample::Command(c) => serde_json::to_value(c),
        AnySample::Feedback(f) => serde_json::to_value(f),
    }
    .unwrap_or(Value::Null);
    if end == TapEnd::Received
        && let Some(o) = v.as_object_mut()
    {
        o.insert("rx_ns".into(), t_ns.into());
        o.insert("accepted".into(), accepted.into());
    }
    v
}

/// A row's message: the row's fields plus its wake time and step.
pub fn row_json<R: Serialize>(wake_ns: u64, step: u64, row: &R) -> Value {
    let mut v = serde_json::to_value(row).unwrap_or(Value::Null);
    if let Some(o) = v.as_object_mut() {
        o.insert("wake_ns".into(), wake_ns.into());
        o.insert("step".into(), step.into());
    }
    v
}

/// The schema of `role`'s rows, from any row's message (the recorder
/// passes the default row's, the live server the first it gets: the same
/// fields with the same JSON types).
pub fn row_schema(role: Role, row_message: &Value) -> Value {
    schema_of_value(&row_schema_name(role), row_message)
}

/// The statistics' schema: a float with no value in the interval (no
/// sample received, say) is NaN, which JSON writes as `null`.
pub fn stats_schema() -> Value {
    let mut s = json_schema::<StatsSample>();
    if let Some(props) = s.get_mut("properties").and_then(Value::as_object_mut) {
        for p in props.values_mut() {
            if p["type"] == "number" {
                p["type"] = json!(["number", "null"]);
            }
        }
    }
    s
}

pub fn status_schema() -> Value {
    json_schema::<StatusSample>()
}

/// The config's message: who sent it and the resolved TOML.
pub fn config_json(role: Role, incarnation: u32, mode: PcMode, toml: &str) -> Value {
    json!({
        "role": role.name(),
        "incarnation": incarnation,
        "mode": mode.name(),
        "toml": toml,
    })
}

pub fn config_schema() -> Value {
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": CONFIG_SCHEMA,
        "type": "object",
        "properties": {
            "role": {"type": "string"},
            "incarnation": {"type": "integer"},
            "mode": {"type": "string"},
            "toml": {"type": "string", "description": "the resolved config (a recording attaches it as config.toml)"},
        },
    })
}

/// JSON as the wire carries it (compact; every f64 in its shortest
/// round-trip form, as the recording holds it).
pub fn to_bytes(v: &Value) -> Vec<u8> {
    serde_json::to_vec(v).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize, Default)]
    struct Row {
        t_s: f64,
        pc_active: u8,
    }

    #[test]
    fn a_row_schema_from_any_row_is_the_default_rows() {
        let default = row_schema(Role::Master, &row_json(0, 0, &Row::default()));
        let real = row_schema(
            Role::Master,
            &row_json(
                12,
                3,
                &Row {
                    t_s: 0.25,
                    pc_active: 1,
                },
            ),
        );
        assert_eq!(default, real);
        assert_eq!(default["properties"]["pc_active"]["type"], "integer");
        assert_eq!(default["properties"]["wake_ns"]["type"], "integer");
        assert_eq!(default["title"], "telepass.master.row");
    }

    #[test]
    fn statistics_without_a_value_are_null_and_allowed() {
        let s = StatsSample {
            wake_p50_us: f64::NAN,
            ..Default::default()
        };
        let v = serde_json::to_value(s).unwrap();
        assert!(v["wake_p50_us"].is_null());
        let schema = stats_schema();
        assert_eq!(
            schema["properties"]["wake_p50_us"]["type"],
            json!(["number", "null"])
        );
        assert_eq!(schema["properties"]["cycles"]["type"], "integer");
    }

    #[test]
    fn received_samples_carry_their_receive_time() {
        let s = AnySample::Command(CommandSample {
            seq: 4,
            ..Default::default()
        });
        let v = sample_json(&s, TapEnd::Received, 99, false);
        assert_eq!(
            (v["seq"].as_u64(), v["rx_ns"].as_u64()),
            (Some(4), Some(99))
        );
        assert_eq!(v["accepted"], false);
        assert!(
            sample_json(&s, TapEnd::Sent, 99, true)
                .get("rx_ns")
                .is_none()
        );
        let (name, schema) = sample_schema(Hop::ShimToMaster, TapEnd::Received);
        assert_eq!(name, "telepass.FeedbackSample.received");
        assert_eq!(schema["properties"]["accepted"]["type"], "boolean");
        assert_eq!(
            sample_topic(PcMode::Ptdpc, Hop::ShimToMaster, TapEnd::Received),
            "/ptdpc/shim_to_master/received"
        );
    }
}
