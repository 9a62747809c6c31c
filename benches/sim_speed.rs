//! Simulator speed: one 40 s experiment at 1 kHz (target: 10,000× real time
//! with the telemetry rows, i.e. at most 4 ms of one core) and a 30 × 30
//! delay × gain sweep of 40 s runs on all cores. Harness-less: prints its figures and writes
//! target/telepass-bench/sim_speed.json.
//!
//! `cargo bench --bench sim_speed` (`-- --quick` for a shorter sweep,
//! `-- --no-sweep` for the single runs only).

use ptdpc::PcMode;
use sim::sweep::{Axis, run_sweep};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    // Single runs only (profiling the engine without the sweep's threads).
    let no_sweep = std::env::args().any(|a| a == "--no-sweep");
    let exp = match config::Experiment::embedded_default() {
        Ok(e) => e,
        Err(e) => {
            eprintln!("embedded preset: {e}");
            std::process::exit(1);
        }
    };
    println!(
        "sim_speed: preset {} ({} s at {} Hz / {} Hz)",
        exp.origin, exp.duration_s, exp.master_hz, exp.slave_hz
    );

    let mut single = serde_json::Map::new();
    println!(
        "{:>8} {:>10} {:>10} {:>10} {:>12}",
        "pc", "record", "median_ms", "min_ms", "x_realtime"
    );
    for mode in PcMode::ALL {
        for record in [false, true] {
            let mut times = Vec::new();
            for _ in 0..if quick { 5 } else { 21 } {
                let t = Instant::now();
                let run = sim::simulate(&exp, mode, record).expect("preset simulates");
                std::hint::black_box(&run.metrics);
                times.push(t.elapsed().as_secs_f64() * 1e3);
            }
            let med = median(times.clone());
            let min = times.iter().copied().fold(f64::INFINITY, f64::min);
            let x_rt = exp.duration_s * 1e3 / med;
            println!(
                "{:>8} {:>10} {:>10.3} {:>10.3} {:>12.0}",
                mode.name(),
                record,
                med,
                min,
                x_rt
            );
            single.insert(
                format!(
                    "{}_{}",
                    mode.name(),
                    if record { "recorded" } else { "metrics_only" }
                ),
                serde_json::json!({ "median_ms": med, "min_ms": min, "x_realtime": x_rt }),
            );
        }
    }

    if no_sweep {
        return;
    }
    let n = if quick { 10 } else { 30 };
    let axes = [
        Axis {
            key: "delay_s".into(),
            values: (0..n)
                .map(|i| 0.05 + 0.45 * i as f64 / (n - 1) as f64)
                .collect(),
        },
        Axis {
            key: "coupling.feedback_gain_nm_per_lbf".into(),
            values: (0..n)
                .map(|i| 0.001 + 0.029 * i as f64 / (n - 1) as f64)
                .collect(),
        },
    ];
    let t = Instant::now();
    let cells =
        run_sweep::<teleop::Vehicle>(&exp, &axes, &[PcMode::Ptdpc], &|| {}).expect("sweep runs");
    let sweep_s = t.elapsed().as_secs_f64();
    let threads = rayon::current_num_threads();
    println!(
        "sweep {n}×{n} (ptdpc; each cell = tracking run + step test, 2 × {} s simulated): {:.2} s wall on {threads} threads, {:.2} ms per cell",
        exp.duration_s,
        sweep_s,
        sweep_s * 1e3 / cells.len() as f64
    );
    let json = serde_json::json!({
        "single_run": single,
        "sweep": { "grid": [n, n], "modes": ["ptdpc"], "cells": cells.len(), "wall_s": sweep_s, "threads": threads },
    });
    if let Ok(dir) = testkit::bench::out_dir() {
        let _ = std::fs::write(
            dir.join("sim_speed.json"),
            serde_json::to_string_pretty(&json).unwrap_or_default(),
        );
        println!("wrote {}", dir.join("sim_speed.json").display());
    }
}
