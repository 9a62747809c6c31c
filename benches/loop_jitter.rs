//! Loop jitter: the runtime's own 1 kHz periodic loop (`rt::PeriodicTimer` on a thread set up
//! with `rt::apply` exactly as the master process sets itself up: pinned, SCHED_FIFO at the
//! master's configured priority, mlockall, prefaulted stack) against rt-tests' `cyclictest` on
//! the same core at the same priority, alternated in short rounds so drift hits both, idle and
//! under `stress-ng` load on the other core and on the same core. The runtime's loop also runs
//! the real `teleop::MasterSide::step` each tick, and that step's execution time is reported.
//!
//! Why per-µs buckets for both: cyclictest reports latencies as whole µs (truncated) in a
//! per-µs histogram, so the runtime's ns latencies are truncated to µs into the same kind of
//! histogram and both sets of percentiles come from one function. The runtime's ns-resolution
//! HdrHistogram figures are kept in the JSON (`wakeup_us_hdr`) and the `.hlog` files.
//!
//! Why the bench holds `/dev/cpu_dma_latency` at 0 µs for the whole run: cyclictest does so by
//! default while it runs and the runtime does not, so without it the comparison would measure
//! the CPU idle-state policy, not the loop. `--no-pm-qos` measures both without it (cyclictest
//! with `--laptop`).
//!
//! `cargo bench --bench loop_jitter` (about 20 s per tool per case), `-- --quick` (about 3 s),
//! `-- --secs N`, `-- --no-pm-qos`, `-- --case NAME` (one case only). Writes target/telepass-bench/loop_jitter.json and
//! loop_jitter_<case>_<path>.hlog. Needs root (or RLIMIT_RTPRIO/MEMLOCK) for real figures;
//! without them it still runs and says what was not applied.

use std::fs::File;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Instant, SystemTime};

use anyhow::{Context as _, Result, anyhow, bail};
use ptdpc::PcMode;
use rt::{HlogWriter, LatencyHistogram, OverrunPolicy, PeriodicTimer, RtApplied, RtRequest};
use serde_json::{Value, json};
use teleop::{FeedbackIn, MasterSide};

const PERIOD_NS: u64 = 1_000_000;
const INTERVAL_US: u64 = PERIOD_NS / 1_000;
/// cyclictest `-h`: per-µs buckets up to 10 ms; above that a sample is an overflow.
const HIST_MAX_US: usize = 10_000;
/// ns-resolution histograms (hlog) clamp at 100 s.
const HDR_MAX_NS: u64 = 100_000_000_000;
/// The loop thread's stack: room for the 256 KiB prefault plus the 64 KiB margin rt keeps.
const LOOP_STACK_BYTES: usize = 2 * 1024 * 1024;
/// Kernel command-line parameters worth recording next to latency figures.
const RT_BOOT_PARAMS: [&str; 10] = [
    "isolcpus",
    "nohz_full",
    "rcu_nocbs",
    "irqaffinity",
    "preempt",
    "threadirqs",
    "idle",
    "cpuidle",
    "processor.max_cstate",
    "intel_idle",
];
/// Simple spring the synthetic feedback follows, so the master's passivity controller has
/// work to do every tick (lbf per rad).
const FEEDBACK_SPRING_LBF_PER_RAD: f64 = 20.0;

/// Per-µs latency histogram with cyclictest's layout: buckets `0..=HIST_MAX_US`, overflows.
#[derive(Debug, Clone)]
struct UsHist {
    buckets: Vec<u64>,
    overflows: u64,
    min_us: u64,
    max_us: u64,
}

impl UsHist {
    fn new() -> Self {
        Self {
            buckets: vec![0; HIST_MAX_US + 1],
            overflows: 0,
            min_us: u64::MAX,
            max_us: 0,
        }
    }

    #[inline]
    fn record(&mut self, us: u64) {
        match self.buckets.get_mut(us as usize) {
            Some(b) => *b += 1,
            None => self.overflows += 1,
        }
        self.min_us = self.min_us.min(us);
        self.max_us = self.max_us.max(us);
    }

    fn merge(&mut self, other: &UsHist) {
        for (a, b) in self.buckets.iter_mut().zip(&other.buckets) {
            *a += b;
        }
        self.overflows += other.overflows;
        self.min_us = self.min_us.min(other.min_us);
        self.max_us = self.max_us.max(other.max_us);
    }

    fn count(&self) -> u64 {
        self.buckets.iter().sum::<u64>() + self.overflows
    }

    /// Samples at or beyond one period late: the cycle ran into the next deadline.
    fn late_ge(&self, us: u64) -> u64 {
        self.buckets.iter().skip(us as usize).sum::<u64>() + self.overflows
    }

    /// Smallest bucket whose cumulative count reaches `q·N` (HdrHistogram's definition); a
    /// quantile that falls among the overflows is reported as the maximum.
    fn quantile_us(&self, q: f64) -> Option<u64> {
        let n = self.count();
        if n == 0 {
            return None;
        }
        let target = ((q * n as f64).ceil() as u64).clamp(1, n);
        let mut cum = 0;
        for (us, c) in self.buckets.iter().enumerate() {
            cum += c;
            if cum >= target {
                return Some(us as u64);
            }
        }
        Some(self.max_us)
    }

    fn summary(&self) -> Value {
        let q = |q| self.quantile_us(q);
        json!({
            "p50": q(0.5), "p99": q(0.99), "p999": q(0.999),
            "max": (self.count() > 0).then_some(self.max_us),
            "min": (self.count() > 0).then_some(self.min_us),
        })
    }

    /// The same samples as ns values (bucket floor), for the `.hlog`.
    fn to_hdr(&self, name: &str) -> Result<LatencyHistogram> {
        let mut h = LatencyHistogram::new(name, HDR_MAX_NS)?;
        for (us, &c) in self.buckets.iter().enumerate() {
            for _ in 0..c {
                h.record(us as u64 * 1_000);
            }
        }
        // cyclictest gives no values for overflows: record them at the reported max.
        for _ in 0..self.overflows {
            h.record(self.max_us * 1_000);
        }
        Ok(h)
    }
}

/// One round of the runtime's loop.
struct TpRound {
    us: UsHist,
    ns: LatencyHistogram,
    exec: LatencyHistogram,
    missed: u64,
    sleep_errors: u64,
    /// (cycle, latency ns) of the round's latest wake-up.
    worst: (u64, u64),
    applied: RtApplied,
}

/// Run `ticks` ticks of the master-like loop on a fresh thread set up by `rt::apply`.
fn telepass_round(
    ticks: u64,
    req: &RtRequest,
    policy: OverrunPolicy,
    master: &MasterSide,
) -> Result<TpRound> {
    let req = req.clone();
    let mut master = master.clone();
    let handle = std::thread::Builder::new()
        .name("loop_jitter".into())
        .stack_size(LOOP_STACK_BYTES)
        .spawn(move || -> Result<TpRound> {
            // Everything the loop touches is allocated before the RT settings, as in master.rs.
            let mut us = UsHist::new();
            let mut ns = LatencyHistogram::new("telepass_wakeup", HDR_MAX_NS)?;
            let mut exec = LatencyHistogram::new("master_step_exec", HDR_MAX_NS)?;
            let applied = rt::apply(&req);
            let period_s = PERIOD_NS as f64 * 1e-9;
            let mut timer = PeriodicTimer::new(PERIOD_NS, policy);
            let mut fb = FeedbackIn::default();
            let mut prev_k: Option<u64> = None;
            let mut missed = 0;
            let mut worst = (0, 0);
            for _ in 0..ticks {
                let tick = timer.wait();
                let lat_ns = tick.wakeup_latency_ns;
                if lat_ns > worst.1 {
                    worst = (tick.cycle, lat_ns);
                }
                us.record(lat_ns / 1_000);
                ns.record(lat_ns);
                missed += tick.missed;

                let k = tick.grid_index;
                let dt_s = prev_k.map_or(period_s, |p| (k - p) as f64 * period_s);
                prev_k = Some(k);
                let t_a = rt::now_ns();
                let (row, out) = master.step(k as f64 * period_s, dt_s, Some(&fb));
                let t_b = rt::now_ns();
                std::hint::black_box(&row);
                exec.record(t_b.saturating_sub(t_a));
                fb = FeedbackIn {
                    f_s_lbf: FEEDBACK_SPRING_LBF_PER_RAD * out.x_m_rad,
                    energy_in_j: 0.0,
                };
            }
            Ok(TpRound {
                us,
                ns,
                exec,
                missed,
                sleep_errors: timer.sleep_errors(),
                worst,
                applied,
            })
        })
        .context("spawn loop thread")?;
    handle.join().map_err(|_| anyhow!("loop thread panicked"))?
}

/// One cyclictest run, parsed.
struct CtRound {
    us: UsHist,
    total: u64,
}

fn cyclictest_args(s: &Settings, loops: u64) -> Vec<String> {
    let mut a: Vec<String> = [
        "-m",
        "-p",
        &s.priority.to_string(),
        "-i",
        &INTERVAL_US.to_string(),
        "-a",
        &s.core.to_string(),
        "-t",
        "1",
        "-h",
        &HIST_MAX_US.to_string(),
        "-q",
        "-l",
        &loops.to_string(),
    ]
    .iter()
    .map(|x| x.to_string())
    .collect();
    if !s.pm_qos {
        a.push("--laptop".into());
    }
    a
}

fn cyclictest_round(s: &Settings, loops: u64) -> Result<CtRound> {
    let out = Command::new("cyclictest")
        .args(cyclictest_args(s, loops))
        .stdin(Stdio::null())
        .output()
        .context("run cyclictest")?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        bail!(
            "cyclictest exited with {}: {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    parse_cyclictest(&stdout)
}

/// Parse `cyclictest -h N -q -t 1` output: `bucket count` lines, then `# Total:`,
/// `# Max Latencies:`, `# Histogram Overflows:` among the summary lines.
fn parse_cyclictest(text: &str) -> Result<CtRound> {
    let mut us = UsHist::new();
    let mut total = None;
    let mut min = None;
    let mut max = None;
    let mut overflows = None;
    let field = |line: &str, key: &str| -> Option<u64> {
        line.strip_prefix(key)?
            .split_whitespace()
            .next()?
            .parse()
            .ok()
    };
    for line in text.lines() {
        if line.starts_with('#') {
            total = total.or(field(line, "# Total:"));
            min = min.or(field(line, "# Min Latencies:"));
            max = max.or(field(line, "# Max Latencies:"));
            overflows = overflows.or(field(line, "# Histogram Overflows:"));
            continue;
        }
        let mut it = line.split_whitespace();
        if let (Some(b), Some(c)) = (it.next(), it.next())
            && let (Ok(b), Ok(c)) = (b.parse::<usize>(), c.parse::<u64>())
            && let Some(slot) = us.buckets.get_mut(b)
        {
            *slot += c;
        }
    }
    let (Some(total), Some(min), Some(max), Some(overflows)) = (total, min, max, overflows) else {
        bail!("cyclictest output lacks its summary lines:\n{text}");
    };
    us.overflows = overflows;
    us.min_us = min;
    us.max_us = max;
    Ok(CtRound { us, total })
}

/// A stress-ng load kept for the whole case; stopped on drop.
struct Stress(Child);

impl Stress {
    fn start(cpu: usize, timeout_s: u64) -> Result<Self> {
        let child = Command::new("stress-ng")
            .args([
                "--cpu",
                "1",
                "--taskset",
                &cpu.to_string(),
                "--timeout",
                &format!("{timeout_s}s"),
                "--quiet",
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .context("start stress-ng")?;
        Ok(Self(child))
    }
}

impl Drop for Stress {
    fn drop(&mut self) {
        // SIGTERM, not SIGKILL: stress-ng's parent then stops its workers.
        if let Ok(pid) = i32::try_from(self.0.id()) {
            // SAFETY: kill with a pid of our own child and a valid signal number.
            unsafe { libc::kill(pid, libc::SIGTERM) };
        }
        let _ = self.0.wait();
    }
}

#[derive(Debug, Clone)]
struct Settings {
    secs: u64,
    rounds: u64,
    priority: u8,
    core: usize,
    pm_qos: bool,
}

fn has_cmd(name: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| {
        std::env::split_paths(&p).any(|d| {
            let f = d.join(name);
            f.is_file()
                && std::fs::metadata(&f)
                    .map(|m| std::os::unix::fs::PermissionsExt::mode(&m.permissions()) & 0o111 != 0)
                    .unwrap_or(false)
        })
    })
}

fn cmd_out(cmd: &str, args: &[&str]) -> Option<String> {
    let out = Command::new(cmd).args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn machine() -> Value {
    let cpu_model = std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|s| {
        s.lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    });
    json!({
        "uname": cmd_out("uname", &["-a"]),
        "nproc": std::thread::available_parallelism().map(|n| n.get()).ok(),
        "cpu_model": cpu_model,
        "preempt_rt": Path::new("/sys/kernel/realtime").exists(),
        // Only the boot parameters that shape real-time behaviour.
        "rt_boot_params": std::fs::read_to_string("/proc/cmdline").ok().map(|c| {
            c.split_whitespace()
                .filter(|t| RT_BOOT_PARAMS.iter().any(|p| t.starts_with(p)))
                .collect::<Vec<_>>()
                .join(" ")
        }),
    })
}

/// User-space SCHED_FIFO/RR threads of other processes ("pid/tid comm FIFO prio cpu N"):
/// on a shared machine they compete with both loops and explain outliers.
fn foreign_rt_threads() -> Vec<String> {
    let me = std::process::id().to_string();
    let mut found = Vec::new();
    let Ok(procs) = std::fs::read_dir("/proc") else {
        return found;
    };
    for p in procs.flatten() {
        let pid = p.file_name().to_string_lossy().to_string();
        if pid == me || !pid.bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        // Kernel threads have an empty cmdline.
        let user_space = std::fs::read(p.path().join("cmdline")).is_ok_and(|c| !c.is_empty());
        let Ok(tasks) = std::fs::read_dir(p.path().join("task")) else {
            continue;
        };
        for t in tasks.flatten().filter(|_| user_space) {
            let Ok(stat) = std::fs::read_to_string(t.path().join("stat")) else {
                continue;
            };
            // Fields after the parenthesised comm: state is field 3; processor 39,
            // rt_priority 40, policy 41.
            let Some((head, rest)) = stat.rsplit_once(')') else {
                continue;
            };
            let comm = head.split_once('(').map_or("?", |(_, c)| c);
            let f: Vec<&str> = rest.split_whitespace().collect();
            let get = |n: usize| f.get(n - 3).copied().unwrap_or("?");
            let policy = match get(41) {
                "1" => "FIFO",
                "2" => "RR",
                _ => continue,
            };
            found.push(format!(
                "{pid}/{} {comm} {policy} {} cpu {}",
                t.file_name().to_string_lossy(),
                get(40),
                get(39)
            ));
        }
    }
    found
}

/// Hold `/dev/cpu_dma_latency` at 0 µs while the returned file stays open.
fn hold_pm_qos() -> std::result::Result<File, String> {
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")
        .map_err(|e| format!("/dev/cpu_dma_latency: {e}"))?;
    f.write_all(&0i32.to_ne_bytes())
        .map_err(|e| format!("/dev/cpu_dma_latency write: {e}"))?;
    Ok(f)
}

fn ratio(a: Option<f64>, b: Option<f64>) -> Value {
    match (a, b) {
        (Some(a), Some(b)) if b > 0.0 => json!((a / b * 1000.0).round() / 1000.0),
        _ => Value::Null,
    }
}

fn get_f(v: &Value, key: &str) -> Option<f64> {
    v.get(key).and_then(Value::as_f64)
}

fn fmt_opt(v: Option<f64>, prec: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.prec$}"))
}

struct Case {
    name: &'static str,
    load: Option<usize>,
    describe: &'static str,
}

fn open_hlog(dir: &Path, case: &str, path: &str, start: SystemTime) -> Result<HlogWriter> {
    let p = dir.join(format!("loop_jitter_{case}_{path}.hlog"));
    Ok(HlogWriter::new(p, start)?)
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let pm_qos = !args.iter().any(|a| a == "--no-pm-qos");
    let secs = match args.iter().position(|a| a == "--secs") {
        Some(i) => args
            .get(i + 1)
            .and_then(|v| v.parse::<u64>().ok())
            .filter(|&v| v > 0)
            .ok_or_else(|| anyhow!("--secs needs a positive whole number of seconds"))?,
        None if quick => 3,
        None => 20,
    };
    let only_case = args
        .iter()
        .position(|a| a == "--case")
        .and_then(|i| args.get(i + 1).cloned());
    let exp = config::Experiment::embedded_default().context("embedded preset")?;
    let ncpu = std::thread::available_parallelism().map_or(1, |n| n.get());
    let settings = Settings {
        secs,
        rounds: secs.clamp(1, 4),
        priority: exp.realtime.master_priority,
        // The master's preset leaves its core unset; pin to the last core, away from CPU 0's
        // housekeeping, and load "the other core" with CPU 0.
        core: exp.realtime.master_core.unwrap_or(ncpu.saturating_sub(1)),
        pm_qos,
    };
    let other_core = if settings.core == 0 { 1 } else { 0 };
    let policy = match exp.realtime.overrun_policy {
        config::OverrunPolicy::Skip => OverrunPolicy::Skip,
        config::OverrunPolicy::CatchUp => OverrunPolicy::CatchUp,
    };
    let req = RtRequest {
        core: Some(settings.core),
        priority: Some(settings.priority),
        mlockall: exp.realtime.mlockall,
        prefault_stack_kib: exp.realtime.prefault_stack_kib,
    };
    let master = MasterSide::new(&exp, PcMode::Ptdpc).context("master side from preset")?;
    let ticks_per_round = settings.secs * 1_000 / settings.rounds;

    let have_ct = has_cmd("cyclictest");
    let have_stress = has_cmd("stress-ng");
    if !have_ct || !have_stress {
        let missing: Vec<&str> = [(!have_ct, "cyclictest"), (!have_stress, "stress-ng")]
            .into_iter()
            .filter_map(|(m, n)| m.then_some(n))
            .collect();
        println!(
            "loop_jitter: {} not found; install with `apt-get install rt-tests stress-ng` \
             (Debian/Ubuntu; `dnf install rt-tests stress-ng` on Fedora). Measuring what \
             can be measured without it.",
            missing.join(" and ")
        );
    }
    let pm_hold = if settings.pm_qos {
        hold_pm_qos()
    } else {
        Err("disabled by --no-pm-qos (cyclictest run with --laptop)".into())
    };
    if let Err(why) = &pm_hold {
        println!("loop_jitter: cpu_dma_latency not held: {why}");
    }

    let out_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/telepass-bench");
    std::fs::create_dir_all(&out_dir).with_context(|| format!("create {}", out_dir.display()))?;

    println!(
        "loop_jitter: {} Hz loop on core {} at SCHED_FIFO {} (the master's configured \
         priority, same for cyclictest), {} s per tool per case in {} alternating rounds of \
         {} ticks",
        1_000_000_000 / PERIOD_NS,
        settings.core,
        settings.priority,
        settings.secs,
        settings.rounds,
        ticks_per_round
    );
    if have_ct {
        println!(
            "cyclictest {}",
            cyclictest_args(&settings, ticks_per_round).join(" ")
        );
    }

    let cases = [
        Case {
            name: "idle",
            load: None,
            describe: "no load",
        },
        Case {
            name: "stress_other_core",
            load: Some(other_core),
            describe: "stress-ng --cpu 1 on the other core",
        },
        Case {
            name: "stress_same_core",
            load: Some(settings.core),
            describe: "stress-ng --cpu 1 on the loop's core",
        },
    ];

    let bench_start = SystemTime::now();
    let bench_t0 = Instant::now();
    let mut cases_json = serde_json::Map::new();
    let mut summary_rows: Vec<(String, Value, Value, Value)> = Vec::new();
    let mut applied_json = Value::Null;
    let mut ct_ok = have_ct;

    for case in &cases {
        if only_case.as_ref().is_some_and(|c| c != case.name) {
            continue;
        }
        if case.load.is_some() && !have_stress {
            println!("\n== {}: skipped (stress-ng not installed)", case.name);
            cases_json.insert(
                case.name.into(),
                json!({"skipped": "stress-ng not installed (apt-get install stress-ng)"}),
            );
            continue;
        }
        println!("\n== {} ({})", case.name, case.describe);
        // The load outlives the case by a margin; it is stopped on drop when the case ends.
        let _stress = match case.load {
            Some(cpu) => {
                let s = Stress::start(cpu, settings.secs * 2 + 30)?;
                // Let the worker start spinning before the first round.
                std::thread::sleep(std::time::Duration::from_millis(300));
                Some(s)
            }
            None => None,
        };
        let loadavg_at_start = std::fs::read_to_string("/proc/loadavg")
            .ok()
            .map(|l| l.trim().to_string());
        let foreign_at_start = foreign_rt_threads();
        if !foreign_at_start.is_empty() {
            println!(
                "warning: other real-time threads are running and compete with both loops: {}",
                foreign_at_start.join(", ")
            );
        }
        let mut tp_us = UsHist::new();
        let mut tp_ns = LatencyHistogram::new("telepass_wakeup", HDR_MAX_NS)?;
        let mut tp_exec = LatencyHistogram::new("master_step_exec", HDR_MAX_NS)?;
        let (mut tp_missed, mut tp_sleep_err) = (0u64, 0u64);
        let mut ct_us = UsHist::new();
        let mut ct_total = 0u64;
        let mut rounds_json = Vec::new();
        let mut tp_log = open_hlog(&out_dir, case.name, "telepass", bench_start)?;
        let mut ct_log = if ct_ok {
            Some(open_hlog(&out_dir, case.name, "cyclictest", bench_start)?)
        } else {
            None
        };
        for round in 0..settings.rounds {
            let t0 = bench_t0.elapsed().as_secs_f64();
            let r = telepass_round(ticks_per_round, &req, policy, &master)?;
            let t1 = bench_t0.elapsed().as_secs_f64();
            tp_log.write_interval(&r.ns, t0, t1 - t0, Some("telepass"))?;
            if round == 0 && applied_json.is_null() {
                for what in &r.applied.not_applied {
                    println!("telepass: warning: not applied: {what}");
                }
                applied_json = serde_json::to_value(&r.applied)?;
            }
            tp_us.merge(&r.us);
            tp_ns.merge(&r.ns);
            tp_exec.merge(&r.exec);
            tp_missed += r.missed;
            tp_sleep_err += r.sleep_errors;
            let mut round_json = json!({
                "round": round,
                "telepass_max_us": r.worst.1 as f64 / 1e3,
                "telepass_max_at_cycle": r.worst.0,
                "telepass_missed": r.missed,
            });

            if let Some(log) = ct_log.as_mut() {
                let t0 = bench_t0.elapsed().as_secs_f64();
                match cyclictest_round(&settings, ticks_per_round) {
                    Ok(c) => {
                        let t1 = bench_t0.elapsed().as_secs_f64();
                        log.write_interval(
                            &c.us.to_hdr("cyclictest")?,
                            t0,
                            t1 - t0,
                            Some("cyclictest"),
                        )?;
                        ct_us.merge(&c.us);
                        ct_total += c.total;
                        round_json["cyclictest_max_us"] = json!(c.us.max_us);
                    }
                    Err(e) => {
                        println!("cyclictest failed, measuring the runtime alone: {e:#}");
                        ct_ok = false;
                    }
                }
            }
            if !ct_ok {
                ct_log = None;
            }
            rounds_json.push(round_json);
        }
        tp_log.flush()?;
        if let Some(log) = ct_log.as_mut() {
            log.flush()?;
        }

        let tp_wake = tp_us.summary();
        let hdr = tp_ns.summary_us();
        let exec = tp_exec.summary_us();
        let exec_json = json!({
            "p50": exec.p50, "p99": exec.p99, "p999": exec.p999, "max": exec.max,
            "mean": exec.mean, "count": exec.count,
        });
        let telepass = json!({
            "wakeup_us": tp_wake,
            "overruns": tp_missed,
            "cycles": tp_us.count(),
            "late_ge_period": tp_us.late_ge(INTERVAL_US),
            "histogram_overflows": tp_us.overflows,
            "sleep_errors": tp_sleep_err,
            "wakeup_us_hdr": {
                "p50": hdr.p50, "p99": hdr.p99, "p999": hdr.p999, "max": hdr.max,
                "mean": hdr.mean,
            },
            "hlog": format!("loop_jitter_{}_telepass.hlog", case.name),
        });
        let (cyclictest, ratios) = if ct_us.count() > 0 {
            let ct_wake = ct_us.summary();
            let ratios: serde_json::Map<String, Value> = ["p50", "p99", "p999", "max"]
                .iter()
                .map(|k| (k.to_string(), ratio(get_f(&tp_wake, k), get_f(&ct_wake, k))))
                .collect();
            (
                json!({
                    "wakeup_us": ct_wake,
                    // Cycles that woke a full period or more late, i.e. ran into the next
                    // deadline (cyclictest reports no missed count of its own).
                    "overruns": ct_us.late_ge(INTERVAL_US),
                    "cycles": ct_us.count(),
                    "histogram_total": ct_total,
                    "histogram_overflows": ct_us.overflows,
                    "hlog": format!("loop_jitter_{}_cyclictest.hlog", case.name),
                }),
                Value::Object(ratios),
            )
        } else {
            (
                Value::Null,
                json!({"p50": null, "p99": null, "p999": null, "max": null}),
            )
        };

        print_case(&telepass, &cyclictest, &ratios, &exec_json);
        summary_rows.push((
            case.name.to_string(),
            telepass.clone(),
            cyclictest.clone(),
            ratios.clone(),
        ));
        cases_json.insert(
            case.name.into(),
            json!({
                "load": case.describe,
                "load_cpu": case.load,
                // Other processes on the machine during the case (this bench adds ~1).
                "loadavg_at_start": loadavg_at_start,
                "foreign_rt_threads_at_start": foreign_at_start,
                "foreign_rt_threads_at_end": foreign_rt_threads(),
                "paths": {"telepass": telepass, "cyclictest": cyclictest},
                "ratios": ratios,
                "exec_time_us": exec_json,
                "rounds": rounds_json,
            }),
        );
    }
    let pm_held = pm_hold.is_ok();
    drop(pm_hold);

    print_summary(&summary_rows);

    let idle = cases_json.get("idle").cloned().unwrap_or(Value::Null);
    let doc = json!({
        "bench": "loop_jitter",
        "date": cmd_out("date", &["-u", "+%Y-%m-%dT%H:%M:%SZ"]),
        "machine": machine(),
        "settings": {
            "priority": settings.priority,
            "core": settings.core,
            "other_core": other_core,
            "interval_us": INTERVAL_US,
            "secs_per_tool_per_case": settings.secs,
            "rounds": settings.rounds,
            "ticks_per_round": ticks_per_round,
            "histogram_max_us": HIST_MAX_US,
            "overrun_policy": format!("{policy:?}"),
            "mlockall": req.mlockall,
            "prefault_stack_kib": req.prefault_stack_kib,
            "cpu_dma_latency_held_0us": pm_held,
            "cyclictest_cmd": ct_ok.then(|| format!(
                "cyclictest {}", cyclictest_args(&settings, ticks_per_round).join(" "))),
            "stress_cmd": have_stress.then_some("stress-ng --cpu 1 --taskset CPU --timeout ..."),
            "master_step": "teleop::MasterSide::step, paper preset, PcMode::Ptdpc",
        },
        "tools": {"cyclictest": have_ct, "stress_ng": have_stress},
        "realtime": applied_json,
        "paths": idle.get("paths").cloned().unwrap_or(Value::Null),
        "ratios": idle.get("ratios").cloned().unwrap_or(Value::Null),
        "exec_time_us": idle.get("exec_time_us").cloned().unwrap_or(Value::Null),
        "cases": Value::Object(cases_json),
    });
    let json_path = out_dir.join("loop_jitter.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&doc)? + "\n")
        .with_context(|| format!("write {}", json_path.display()))?;
    println!(
        "\nwrote {} (and .hlog files) in {:.0} s",
        json_path.display(),
        bench_t0.elapsed().as_secs_f64()
    );
    Ok(())
}

fn row_vals(v: &Value) -> [Option<f64>; 4] {
    let w = v.get("wakeup_us").unwrap_or(v);
    [
        get_f(w, "p50"),
        get_f(w, "p99"),
        get_f(w, "p999"),
        get_f(w, "max"),
    ]
}

fn print_case(tp: &Value, ct: &Value, ratios: &Value, exec: &Value) {
    println!(
        "{:<12} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "wake-up", "p50 µs", "p99 µs", "p99.9 µs", "max µs", "cycles", "overruns"
    );
    for (name, v) in [("telepass", tp), ("cyclictest", ct)] {
        let [a, b, c, d] = row_vals(v);
        println!(
            "{:<12} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
            name,
            fmt_opt(a, 0),
            fmt_opt(b, 0),
            fmt_opt(c, 0),
            fmt_opt(d, 0),
            fmt_opt(get_f(v, "cycles"), 0),
            fmt_opt(get_f(v, "overruns"), 0),
        );
    }
    let [a, b, c, d] = row_vals(ratios);
    println!(
        "{:<12} {:>9} {:>9} {:>9} {:>9}",
        "ratio t/c",
        fmt_opt(a, 2),
        fmt_opt(b, 2),
        fmt_opt(c, 2),
        fmt_opt(d, 2)
    );
    let [a, b, c, d] = row_vals(exec);
    println!(
        "{:<12} {:>9} {:>9} {:>9} {:>9}   (MasterSide::step exec time)",
        "step exec",
        fmt_opt(a, 2),
        fmt_opt(b, 2),
        fmt_opt(c, 2),
        fmt_opt(d, 2)
    );
}

fn print_summary(rows: &[(String, Value, Value, Value)]) {
    println!("\nsummary: wake-up latency µs telepass / cyclictest (ratio), overruns t / c");
    println!(
        "{:<18} {:>18} {:>18} {:>18} {:>20} {:>10}",
        "case", "p50", "p99", "p99.9", "max", "overruns"
    );
    for (name, tp, ct, ratios) in rows {
        let t = row_vals(tp);
        let c = row_vals(ct);
        let r = row_vals(ratios);
        let cell = |i: usize| {
            format!(
                "{}/{} ({})",
                fmt_opt(t[i], 0),
                fmt_opt(c[i], 0),
                fmt_opt(r[i], 2)
            )
        };
        println!(
            "{:<18} {:>18} {:>18} {:>18} {:>20} {:>10}",
            name,
            cell(0),
            cell(1),
            cell(2),
            cell(3),
            format!(
                "{}/{}",
                fmt_opt(get_f(tp, "overruns"), 0),
                fmt_opt(get_f(ct, "overruns"), 0)
            )
        );
    }
}
