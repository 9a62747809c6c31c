//! The wheel in process against the wheel as a device process, in one run
//! of the bench: the real `telepass run` on `rt-config/deterministic.toml`
//! (ptdpc), once with the models inside the sides and once with `--hil`
//! (`telepass plant` for the wheel and the vehicle), alternated round by
//! round (ABBA…) so the machine's drift falls on both alike.
//!
//! Per round, from the processes' own result files:
//! - the master's execution time (wake → end of its cycle's work) and
//!   wake-up latency, both configurations;
//! - sensing → actuation with `--hil`: the wheel plant's histogram of its
//!   state's stamp → the command computed from it received, on its clock.
//!   In process the sensors are read and the motor written inside the same
//!   master step, so that latency is bounded by the step's execution time
//!   (reported as such, not measured apart).
//!
//! Prints a table per round, the median and the worst round, and the
//! ratios hil / in process; writes `target/telepass-bench/hil_latency.json`.
//! `cargo bench --bench hil_latency` (3 rounds × 2 × 10 s; `-- --quick`:
//! 1 round × 2 × 3 s). `TELEPASS_BIN=PATH` picks the binary.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use testkit::bench;

/// One configuration's figures of one round (µs).
#[derive(Debug, Clone, Copy, Default)]
struct Figures {
    exec_p50: f64,
    exec_p99: f64,
    wake_p50: f64,
    wake_p99: f64,
    /// `--hil` only: the wheel plant's sense → actuate.
    s2a_p50: f64,
    s2a_p99: f64,
    s2a_max: f64,
}

fn read(path: &Path) -> Result<Value> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    Ok(serde_json::from_str(&text)?)
}

fn pct(v: &Value, key: &str) -> f64 {
    v["percentiles_us"][key].as_f64().unwrap_or(f64::NAN)
}

/// One `telepass run`; its master's (and wheel plant's) figures.
fn run(bin: &Path, config: &Path, out: &Path, namespace: &str, hil: bool) -> Result<Figures> {
    let mut cmd = Command::new(bin);
    cmd.args(["run", "--pc", "ptdpc", "--namespace", namespace])
        .arg("--config")
        .arg(config)
        .arg("--out")
        .arg(out);
    if hil {
        cmd.arg("--hil");
    }
    let o = cmd.output()?;
    if !o.status.success() {
        bail!(
            "telepass run{}: {}",
            if hil { " --hil" } else { "" },
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let dir = out.join("ptdpc/processes");
    let m = read(&dir.join("master-0.json"))?;
    let t = &m["loop_timing"];
    let mut f = Figures {
        exec_p50: pct(&t["exec_time"], "p50"),
        exec_p99: pct(&t["exec_time"], "p99"),
        wake_p50: pct(&t["wakeup_latency"], "p50"),
        wake_p99: pct(&t["wakeup_latency"], "p99"),
        ..Figures::default()
    };
    if hil {
        let w = read(&dir.join("wheel-0.json"))?;
        let s = &w["plant"]["sense_to_actuate"];
        (f.s2a_p50, f.s2a_p99, f.s2a_max) = (pct(s, "p50"), pct(s, "p99"), pct(s, "max"));
        let stale = m["device"]["stale_steps"].as_u64().unwrap_or(0);
        if stale > 0 {
            println!("  note: the master had {stale} stale device steps in this round");
        }
        let out_of_step = w["plant"]["out_of_step"].as_u64().unwrap_or(0);
        if out_of_step > 0 {
            println!("  note: {out_of_step} wheel plant cycles out of lockstep with the master");
        }
    }
    Ok(f)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn worst(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NAN, f64::max)
}

fn main_inner(quick: bool) -> Result<()> {
    let (rounds, duration_s) = if quick { (1, 3.0) } else { (3, 10.0) };
    let bin = bench::telepass_binary()?;
    let work: PathBuf = std::env::temp_dir().join(format!("telepass-hil-{}", std::process::id()));
    std::fs::create_dir_all(&work)?;
    let config = testkit::det_config(&work, duration_s, &[]);
    println!(
        "hil_latency: {rounds} round(s) × (in process, --hil) × {duration_s} s, deterministic.toml, ptdpc"
    );
    println!("binary: {}", bin.display());
    let mut inproc = Vec::new();
    let mut hil = Vec::new();
    for r in 0..rounds {
        // ABBA: odd rounds start with --hil.
        let order = if r % 2 == 0 {
            [false, true]
        } else {
            [true, false]
        };
        for h in order {
            let name = if h { "hil" } else { "inproc" };
            let out = work.join(format!("{name}-{r}"));
            let ns = format!("hilb{}_{name}_{r}", std::process::id());
            let f = run(&bin, &config, &out, &ns, h)?;
            println!(
                "round {r} {name:>6}: master exec p50 {:6.1} p99 {:6.1} µs, wake p50 {:5.1} p99 {:6.1} µs{}",
                f.exec_p50,
                f.exec_p99,
                f.wake_p50,
                f.wake_p99,
                if h {
                    format!(
                        ", sense→actuate p50 {:.1} p99 {:.1} max {:.1} µs",
                        f.s2a_p50, f.s2a_p99, f.s2a_max
                    )
                } else {
                    String::new()
                }
            );
            if h { hil.push(f) } else { inproc.push(f) }
        }
    }
    let _ = std::fs::remove_dir_all(&work);
    let col = |v: &[Figures], g: fn(&Figures) -> f64| v.iter().map(g).collect::<Vec<_>>();
    let summary = |g: fn(&Figures) -> f64| {
        let (a, b) = (col(&inproc, g), col(&hil, g));
        let (ma, mb) = (median(a.clone()), median(b.clone()));
        json!({
            "in_process": { "median": ma, "worst": worst(&a), "rounds": a },
            "hil": { "median": mb, "worst": worst(&b), "rounds": b },
            "ratio_hil_over_in_process": mb / ma,
        })
    };
    let exec_p50 = summary(|f| f.exec_p50);
    let exec_p99 = summary(|f| f.exec_p99);
    let wake_p99 = summary(|f| f.wake_p99);
    let s2a = |g: fn(&Figures) -> f64| {
        let v = col(&hil, g);
        json!({ "median": median(v.clone()), "worst": worst(&v), "rounds": v })
    };
    let (s2a_p50, s2a_p99, s2a_max) = (s2a(|f| f.s2a_p50), s2a(|f| f.s2a_p99), s2a(|f| f.s2a_max));
    println!();
    println!("median (worst) over {rounds} round(s)     in process        --hil      hil/in");
    for (label, v) in [
        ("master exec p50 (µs)", &exec_p50),
        ("master exec p99 (µs)", &exec_p99),
        ("master wake p99 (µs)", &wake_p99),
    ] {
        println!(
            "{label:<32} {:7.1} ({:7.1}) {:7.1} ({:7.1})  ×{:.2}",
            v["in_process"]["median"].as_f64().unwrap_or(f64::NAN),
            v["in_process"]["worst"].as_f64().unwrap_or(f64::NAN),
            v["hil"]["median"].as_f64().unwrap_or(f64::NAN),
            v["hil"]["worst"].as_f64().unwrap_or(f64::NAN),
            v["ratio_hil_over_in_process"].as_f64().unwrap_or(f64::NAN),
        );
    }
    for (label, v) in [
        ("sense→actuate p50 (µs)", &s2a_p50),
        ("sense→actuate p99 (µs)", &s2a_p99),
        ("sense→actuate max (µs)", &s2a_max),
    ] {
        println!(
            "{label:<32} ≤ exec (same step) {:7.1} ({:7.1})",
            v["median"].as_f64().unwrap_or(f64::NAN),
            v["worst"].as_f64().unwrap_or(f64::NAN),
        );
    }
    let report = json!({
        "bench": "hil_latency",
        "quick": quick,
        "rounds": rounds,
        "duration_s": duration_s,
        "master_exec_p50_us": exec_p50,
        "master_exec_p99_us": exec_p99,
        "master_wake_p99_us": wake_p99,
        "sense_to_actuate_us": { "p50": s2a_p50, "p99": s2a_p99, "max": s2a_max,
            "in_process": "read and written inside one master step: bounded by its execution time" },
        "definitions": {
            "exec": "the master's wake → end of its cycle's work (loop_timing.exec_time)",
            "sense_to_actuate": "the wheel plant's state stamp → the command computed from it received (its clock)",
        },
        "binary": bin.display().to_string(),
        "machine": bench::machine(json!({})),
        "date": bench::utc_now(),
    });
    let out = bench::out_dir()?.join("hil_latency.json");
    std::fs::write(&out, serde_json::to_string_pretty(&report)? + "\n")?;
    println!("wrote {}", out.display());
    Ok(())
}

fn main() {
    if let Err(e) = main_inner(std::env::args().any(|a| a == "--quick")) {
        eprintln!("hil_latency: {e:#}");
        std::process::exit(1);
    }
}
