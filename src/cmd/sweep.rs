//! `telepass sweep`: stability/tracking grid, or `--perturb` robustness study.

use super::common::{LazyProgress, PcChoice, load_experiment, pc_modes};
use anyhow::{Context, Result, bail};
use ptdpc::PcMode;
use report::OutputDir;
use sim::ScenarioSweep;
use sim::perturb::{PerturbSpec, run_perturb};
use sim::sweep::{Axis, CellResult, parse_values, run_sweep};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;

#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// Experiment TOML (default: the embedded paper.toml preset).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Mean one-way delay values (s), both directions: `start:stop:n` or `a,b,c`.
    #[arg(long, default_value = "0.05:0.5:10")]
    delays: String,
    /// Values of the scenario's gain, `start:stop:n` or `a,b,c`: the vehicle's
    /// force-reflection gain (Nm per lbf; default 0.001:0.03:10), two_mass_pd's
    /// Kp (N/m; 5:100:10), wall_contact's wall stiffness (N/m; 1000:20000:10).
    #[arg(long)]
    gains: Option<String>,
    /// Config key the gain axis varies instead of the scenario's natural gain,
    /// e.g. `--gain-key ptdpc.master.b` (then `--gains` is required): the heat
    /// maps are delay × this key.
    #[arg(long, value_name = "KEY")]
    gain_key: Option<String>,
    /// Extra axis over any config key, e.g. `--axis ptdpc.master.b=20,80,320`. Repeatable.
    #[arg(long = "axis", value_name = "KEY=VALUES")]
    axes: Vec<String>,
    /// Mode to sweep, or all of them.
    #[arg(long, value_name = "MODE", default_value = "all")]
    pc: PcChoice,
    /// Run length of each cell (s); default: the preset's duration.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Robustness study instead of a grid: random plant/link draws around the preset.
    #[arg(long)]
    perturb: bool,
    /// --perturb: number of draws.
    #[arg(long, default_value_t = 100)]
    draws: usize,
    /// --perturb: relative plant parameter spread (0.25 = ±25 %).
    #[arg(long, default_value_t = 0.25)]
    spread: f64,
    /// --perturb: mean one-way delay range (s), `min:max`.
    #[arg(long, default_value = "0.1:0.3")]
    delay_range: String,
    /// Output folder (default: <output.dir>/sweep).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

pub fn run(args: SweepArgs) -> Result<ExitCode> {
    let mut exp = load_experiment(args.config.as_deref())?;
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration {d}: must be a positive number of seconds");
        }
        exp.duration_s = d;
    }
    if args.perturb && exp.scenario != config::ScenarioKind::Vehicle {
        bail!(
            "--perturb draws the vehicle's plant parameters; scenario {} has a grid sweep only",
            exp.scenario
        );
    }
    let out_dir = args.out.clone().unwrap_or_else(|| {
        exp.output
            .dir
            .join(if args.perturb { "perturb" } else { "sweep" })
    });
    let out = OutputDir::create(&out_dir)
        .with_context(|| format!("creating output folder {}", out_dir.display()))?;
    if args.perturb {
        perturb(&args, &exp, &out)?;
    } else {
        teleop::with_scenario!(exp.scenario, S => grid::<S>(&args, &exp, &out))?;
    }
    let final_dir = out.finish()?;
    println!("wrote {}", final_dir.display());
    Ok(ExitCode::SUCCESS)
}

fn counter(label: &str, total: usize) -> (Mutex<(usize, LazyProgress)>, usize) {
    (Mutex::new((0, LazyProgress::new(label))), total.max(1))
}

/// The grid sweep of scenario `S`, the config's.
fn grid<S: ScenarioSweep>(
    args: &SweepArgs,
    exp: &config::Experiment,
    out: &OutputDir,
) -> Result<()> {
    let modes = pc_modes(Some(args.pc), exp);
    let (gain_key, gain_values, gain_label) = match &args.gain_key {
        None => (
            S::GAIN.key.to_string(),
            args.gains.as_deref().unwrap_or(S::GAIN.values),
            S::GAIN.label.to_string(),
        ),
        Some(key) => {
            let Some(values) = args.gains.as_deref() else {
                bail!("--gain-key {key}: give its values with --gains");
            };
            (key.clone(), values, key.clone())
        }
    };
    let gain_values = parse_values(gain_values).map_err(|e| anyhow::anyhow!("--gains {e}"))?;
    if args.gain_key.is_some() {
        // Fail now, naming the key, rather than in the middle of the sweep.
        exp.with_overrides(&[(gain_key.clone(), format!("{:?}", gain_values[0]))])
            .map_err(anyhow::Error::msg)?;
    }
    let mut axes = vec![
        Axis {
            key: "delay_s".into(),
            values: parse_values(&args.delays).map_err(|e| anyhow::anyhow!("--delays {e}"))?,
        },
        Axis {
            key: gain_key.clone(),
            values: gain_values,
        },
    ];
    for spec in &args.axes {
        let (key, values) = spec
            .split_once('=')
            .with_context(|| format!("--axis {spec:?}: expected KEY=VALUES"))?;
        let values = parse_values(values).map_err(|e| anyhow::anyhow!("--axis {key}: {e}"))?;
        // Fail now, naming the key, rather than in the middle of the sweep.
        exp.with_overrides(&[(key.to_string(), format!("{:?}", values[0]))])
            .map_err(anyhow::Error::msg)?;
        axes.push(Axis {
            key: key.into(),
            values,
        });
    }
    let cells: usize = axes.iter().map(|a| a.values.len()).product::<usize>() * modes.len();
    let (progress, total) = counter("sweep", cells);
    let tick = || {
        if let Ok(mut p) = progress.lock() {
            p.0 += 1;
            let f = p.0 as f64 / total as f64;
            p.1.set(f);
        }
    };
    let started = std::time::Instant::now();
    let results = run_sweep::<S>(exp, &axes, &modes, &tick)?;
    if let Ok(mut p) = progress.lock() {
        p.1.finish();
    }
    let wall = started.elapsed().as_secs_f64();
    write_grid_csv(&out.path("sweep.csv"), &axes, &results)?;
    for mode in &modes {
        heatmaps::<S>(out, &axes, &results, *mode, &gain_label)?;
    }
    print_grid_summary::<S>(&axes, &modes, &results, args.gain_key.as_deref());
    let runs = S::RUNS_PER_CELL;
    println!(
        "{} cells × {runs} run{} of {:.0} s each in {:.2} s wall",
        results.len(),
        if runs == 1 { "" } else { "s" },
        exp.duration_s,
        wall
    );
    Ok(())
}

fn write_grid_csv(path: &std::path::Path, axes: &[Axis], results: &[CellResult]) -> Result<()> {
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
    );
    let keys: Vec<&str> = axes.iter().map(|a| a.key.as_str()).collect();
    let columns: Vec<&str> = results
        .first()
        .map(|r| r.columns.iter().map(|(k, _)| *k).collect())
        .unwrap_or_default();
    writeln!(
        f,
        "pc,{},stable,residual_ratio,{}",
        keys.join(","),
        columns.join(",")
    )?;
    for r in results {
        let point: Vec<String> = r.point.iter().map(|(_, v)| format!("{v}")).collect();
        let values: Vec<String> = r.columns.iter().map(|(_, v)| format!("{v}")).collect();
        writeln!(
            f,
            "{},{},{},{},{}",
            r.pc,
            point.join(","),
            r.stable,
            r.residual_ratio,
            values.join(",")
        )?;
    }
    f.flush()?;
    Ok(())
}

/// One heat map per mode over the first two axes (extra axes: one map per
/// combination is too many; the CSV holds them all, the map uses the first
/// value of every extra axis).
fn heatmaps<S: ScenarioSweep>(
    out: &OutputDir,
    axes: &[Axis],
    results: &[CellResult],
    mode: PcMode,
    gain_label: &str,
) -> Result<()> {
    let (xs, ys) = (&axes[0].values, &axes[1].values);
    let mut cells = vec![f64::NAN; xs.len() * ys.len()];
    let mut unstable = vec![false; xs.len() * ys.len()];
    for r in results.iter().filter(|r| r.pc == mode) {
        let extra_first = r
            .point
            .iter()
            .skip(2)
            .zip(axes.iter().skip(2))
            .all(|((_, v), a)| a.values.first() == Some(v));
        if !extra_first {
            continue;
        }
        let ix = xs.iter().position(|x| *x == r.point[0].1);
        let iy = ys.iter().position(|y| *y == r.point[1].1);
        if let (Some(ix), Some(iy)) = (ix, iy) {
            cells[iy * xs.len() + ix] = r.heat;
            unstable[iy * xs.len() + ix] = !r.stable;
        }
    }
    report::plot_heatmap_with_marks(
        out.path(format!("heatmap_{mode}.png")),
        &S::heat_title(mode),
        "mean one-way delay (s)",
        xs,
        gain_label,
        ys,
        &cells,
        S::HEAT_LEGEND,
        &unstable,
    )?;
    Ok(())
}

fn print_grid_summary<S: ScenarioSweep>(
    axes: &[Axis],
    modes: &[PcMode],
    results: &[CellResult],
    gain_key: Option<&str>,
) {
    println!(
        "highest stable {} per delay ({}):",
        gain_key.unwrap_or(S::GAIN.name),
        S::CRITERION
    );
    print!("{:>10}", "delay_s");
    for m in modes {
        print!("{:>12}", m.name());
    }
    println!();
    for d in &axes[0].values {
        print!("{d:>10.3}");
        for m in modes {
            let best = results
                .iter()
                .filter(|r| r.pc == *m && r.point[0].1 == *d && r.stable)
                .map(|r| r.point[1].1)
                .fold(f64::NAN, f64::max);
            if best.is_nan() {
                print!("{:>12}", "none");
            } else {
                print!("{best:>12.4}");
            }
        }
        println!();
    }
    for m in modes {
        let mine: Vec<&CellResult> = results.iter().filter(|r| r.pc == *m).collect();
        let stable = mine.iter().filter(|r| r.stable).count();
        let mut heat: Vec<f64> = mine.iter().map(|r| r.heat).collect();
        heat.sort_by(f64::total_cmp);
        let median = heat.get(heat.len() / 2).copied().unwrap_or(f64::NAN);
        println!(
            "{:>6}: {stable}/{} cells stable, median {} {median:.3}",
            m.name(),
            mine.len(),
            S::HEAT_NAME
        );
    }
}

fn perturb(args: &SweepArgs, exp: &config::Experiment, out: &OutputDir) -> Result<()> {
    let (lo, hi) = args
        .delay_range
        .split_once(':')
        .and_then(|(a, b)| Some((a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?)))
        .filter(|(a, b)| a.is_finite() && b.is_finite() && *a >= 0.0 && a <= b)
        .with_context(|| {
            format!(
                "--delay-range {:?}: expected min:max seconds",
                args.delay_range
            )
        })?;
    if !(args.spread.is_finite() && (0.0..1.0).contains(&args.spread)) {
        bail!("--spread {}: must be in [0, 1)", args.spread);
    }
    if args.draws == 0 {
        bail!("--draws must be at least 1");
    }
    let spec = PerturbSpec {
        draws: args.draws,
        spread: args.spread,
        delay_min_s: lo,
        delay_max_s: hi,
        seed: exp.seed,
    };
    let (progress, total) = counter("perturb", spec.draws);
    let tick = || {
        if let Ok(mut p) = progress.lock() {
            p.0 += 1;
            let f = p.0 as f64 / total as f64;
            p.1.set(f);
        }
    };
    let (draws, summary) = run_perturb(exp, &spec, &tick)?;
    if let Ok(mut p) = progress.lock() {
        p.1.finish();
    }
    let mut w = csv_writer(&out.path("perturb.csv"))?;
    for d in &draws {
        w.serialize(d)?;
    }
    w.flush()?;
    let json = serde_json::json!({ "config": exp.resolved_json(), "summary": summary });
    std::fs::write(
        out.path("perturb.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    println!(
        "{} draws (plant ±{:.0} %, mean delay {lo}–{hi} s) on {}:",
        summary.draws,
        summary.spread * 100.0,
        exp.origin
    );
    println!(
        "  PTDPC lowers human effort in {:.0} % of draws (median ratio on/off {:.3})",
        summary.fraction_lower_effort * 100.0,
        summary.median_effort_ratio
    );
    println!(
        "  PTDPC lowers command error in {:.0} % of draws (median ratio on/off {:.3})",
        summary.fraction_lower_error * 100.0,
        summary.median_iae_ratio
    );
    println!("  both in {:.0} % of draws", summary.fraction_both * 100.0);
    Ok(())
}

fn csv_writer(path: &std::path::Path) -> Result<csv::Writer<std::fs::File>> {
    csv::Writer::from_path(path).with_context(|| format!("creating {}", path.display()))
}
