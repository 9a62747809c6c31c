//! Shim fidelity: how closely the real `telepass shim` process delivers the
//! delay its link model asked for, and whether the loss it applies matches
//! the configured rate. Harness-less: prints a table and writes
//! `target/telepass-bench/shim_fidelity.json` plus one `.hlog` per profile.
//!
//! `cargo bench --bench shim_fidelity` (≈ 8 s of traffic per profile;
//! `-- --quick` ≈ 2 s). `TELEPASS_SHIMFID_POLL_US=N` sets the receiver's poll
//! period (default 20 µs); `TELEPASS_BIN=PATH` picks the binary.
//!
//! Per profile (constant 1/10/100/500 ms, and normal 150 ± 30 ms with AR(1)
//! correlation 0.5 and Bernoulli 5 % loss) the bench writes an experiment TOML
//! (`rt-config/deterministic.toml` with `[link.forward]` replaced), starts
//! `telepass shim` on it (core 0, the config's shim priority) and plays master,
//! slave and supervisor itself on one thread (core 1, the master's priority):
//! it waits for the shim's `Ready` heartbeat, publishes the start command on
//! `control` (as the supervisor does), then sends `CommandSample`s on the
//! master→shim service at 1 kHz on the start's grid, stamped with
//! CLOCK_MONOTONIC `t_send_ns`, and polls shim→slave every poll period,
//! stamping each arrival. After a drain of (longest delay + margin) it stops
//! the shim with SIGINT, waits for it and reads its result file.
//!
//! Figures per profile, all against `requested_delay_ns` (the delay the
//! shim's link model drew, stamped in the sample):
//! - `error_us`: delivered − requested, delivered = receiver's arrival stamp −
//!   `t_send_ns` (includes the shim→slave hop and up to one poll period);
//! - `shim_error_us`: `shim_tx_ns − t_send_ns` − requested, the release error;
//! - `release_lateness_us`: the shim's own histogram of `shim_tx` − scheduled
//!   release, read from its result file (without relay it is the same
//!   quantity as `shim_error_us`, measured inside the shim: a cross-check);
//! - loss: 1 − distinct sequence numbers received / sent, with the 99 %
//!   Wilson score interval. The configured rate lies inside that interval
//!   exactly when the measured rate lies inside the normal-approximation
//!   99 % acceptance band of the configured rate, p ± z·√(p(1−p)/n) (the
//!   Wilson interval inverts that score test); both are in the JSON.
//!
//! Binary (`testkit::bench::telepass_binary`): `TELEPASS_BIN`, else
//! `telepass` next to the bench executable's parent directory
//! (`<target>/release/telepass`, which `cargo bench` builds), else
//! `<workspace>/target/release/telepass`; if none exists it runs
//! `cargo build --release --bin telepass` and looks again.

use std::fs::File;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, SystemTime};

use anyhow::{Context, Result, anyhow, bail};
use iceoryx2::port::update_connections::UpdateConnections;
use protocol::{
    CommandSample, ControlCommand, ControlSample, ProcState, Role, SERVICE_CONTROL,
    SERVICE_MASTER_TO_SHIM, SERVICE_SHIM_TO_SLAVE, SERVICE_STATUS, ServiceQos, StatusSample,
    WirePcMode, make_node, open_publisher, open_subscriber,
};
use rt::{HlogWriter, LatencyHistogram, Percentiles, RtRequest};
use runtime::iox::{Pub, Sub, publish};
use testkit::bench;

/// The master's 1 kHz command period.
const PERIOD_NS: u64 = 1_000_000;
/// Histogram ceiling (10 s): nothing a profile here produces saturates.
const HIST_MAX_NS: u64 = 10_000_000_000;
/// 99 % two-sided normal quantile.
const Z99: f64 = 2.575_829_303_548_901;
const DEFAULT_POLL_US: u64 = 20;
/// Lead of the start command: the shim polls `control` every 1 ms before it.
const START_LEAD_NS: u64 = 200_000_000;
const READY_TIMEOUT: Duration = Duration::from_secs(20);
const STOP_TIMEOUT: Duration = Duration::from_secs(10);

#[derive(Debug, Clone)]
struct Profile {
    name: &'static str,
    describe: String,
    delay_toml: String,
    loss_p: f64,
    /// Longest delay the profile can draw, plus margin: the receive drain.
    drain_ns: u64,
}

fn profiles() -> Vec<Profile> {
    let constant = |name, ms: u64| Profile {
        name,
        describe: format!("constant {ms} ms, no loss"),
        delay_toml: format!("delay = \"constant\"\ndelay_s = {}\n", ms as f64 / 1e3),
        loss_p: 0.0,
        drain_ns: ms * 1_000_000 + 300_000_000,
    };
    vec![
        constant("const_1ms", 1),
        constant("const_10ms", 10),
        constant("const_100ms", 100),
        constant("const_500ms", 500),
        Profile {
            name: "jitter_normal_150ms",
            describe: "normal 150 ± 30 ms (min 50 ms, AR(1) 0.5), Bernoulli 5 % loss".into(),
            delay_toml: "delay = \"normal\"\nmean_s = 0.15\nstd_s = 0.03\nmin_s = 0.05\n\
                         correlation = 0.5\n"
                .into(),
            loss_p: 0.05,
            // > mean + 20σ: nothing still in flight when the drain ends.
            drain_ns: 1_000_000_000,
        },
    ]
}

/// `deterministic.toml` with its `[link.forward]` table replaced by `p`'s.
fn experiment_toml(base: &str, p: &Profile) -> Result<String> {
    let start = base
        .find("[link.forward]")
        .context("no [link.forward] in the base config")?;
    let end = base[start..]
        .find("[link.backward]")
        .map(|i| start + i)
        .context("no [link.backward] after [link.forward]")?;
    let loss = if p.loss_p > 0.0 {
        format!("loss = \"bernoulli\"\nloss_p = {}\n", p.loss_p)
    } else {
        "loss = \"none\"\n".into()
    };
    let forward = format!(
        "[link.forward]  # shim_fidelity profile {}\n{}{}reorder = \"deliver_all\"\ncapacity = 4096\n\n",
        p.name, p.delay_toml, loss
    );
    Ok(format!("{}{}{}", &base[..start], forward, &base[end..]))
}

// ---------------------------------------------------------------- helpers

fn poll_ns() -> u64 {
    std::env::var("TELEPASS_SHIMFID_POLL_US")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
        .unwrap_or(DEFAULT_POLL_US)
        * 1_000
}

fn hist(name: &str) -> Result<LatencyHistogram> {
    Ok(LatencyHistogram::new(name, HIST_MAX_NS)?)
}

/// Wilson score interval of `k` successes in `n` trials at quantile `z`.
fn wilson(k: u64, n: u64, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (n, p) = (n as f64, k as f64 / n as f64);
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

// ---------------------------------------------------------------- measuring

/// What the bench's master/slave thread measured for one profile.
#[derive(Debug)]
struct Measured {
    sent: u64,
    send_errors: u64,
    /// Sends later than one period behind their grid slot.
    sends_late: u64,
    received: u64,
    distinct: u64,
    duplicates: u64,
    reordered: u64,
    /// Samples with a sequence number this run never sent.
    foreign: u64,
    receive_errors: u64,
    /// Delivered (or released) before the requested delay: should stay 0.
    early_delivered: u64,
    early_released: u64,
    delivered_err: LatencyHistogram,
    shim_err: LatencyHistogram,
    hop: LatencyHistogram,
    shim_rx_wait: LatencyHistogram,
    send_lateness: LatencyHistogram,
    req_sum_s: f64,
    req_sumsq_s2: f64,
    req_min_ns: u64,
    req_max_ns: u64,
    bench_sched: String,
    bench_not_applied: Vec<String>,
    wall_s: f64,
}

impl Measured {
    fn new() -> Result<Self> {
        Ok(Self {
            sent: 0,
            send_errors: 0,
            sends_late: 0,
            received: 0,
            distinct: 0,
            duplicates: 0,
            reordered: 0,
            foreign: 0,
            receive_errors: 0,
            early_delivered: 0,
            early_released: 0,
            delivered_err: hist("delivered_error")?,
            shim_err: hist("shim_release_error")?,
            hop: hist("shim_to_receiver")?,
            shim_rx_wait: hist("send_to_shim_rx")?,
            send_lateness: hist("send_lateness")?,
            req_sum_s: 0.0,
            req_sumsq_s2: 0.0,
            req_min_ns: u64::MAX,
            req_max_ns: 0,
            bench_sched: String::new(),
            bench_not_applied: Vec::new(),
            wall_s: 0.0,
        })
    }

    #[inline]
    fn on_receive(&mut self, v: &CommandSample, rx_ns: u64, seen: &mut [u8], last_seq: &mut u64) {
        self.received += 1;
        let Some(slot) = usize::try_from(v.seq).ok().and_then(|i| seen.get_mut(i)) else {
            self.foreign += 1;
            return;
        };
        if *slot > 0 {
            self.duplicates += 1;
            return;
        }
        *slot = 1;
        self.distinct += 1;
        if self.distinct > 1 && v.seq < *last_seq {
            self.reordered += 1;
        }
        *last_seq = (*last_seq).max(v.seq);
        let req = v.requested_delay_ns;
        let delivered = rx_ns.saturating_sub(v.t_send_ns);
        let released = v.shim_tx_ns.saturating_sub(v.t_send_ns);
        self.early_delivered += u64::from(delivered < req);
        self.early_released += u64::from(released < req);
        self.delivered_err.record(delivered.saturating_sub(req));
        self.shim_err.record(released.saturating_sub(req));
        self.hop.record(rx_ns.saturating_sub(v.shim_tx_ns));
        self.shim_rx_wait
            .record(v.shim_rx_ns.saturating_sub(v.t_send_ns));
        let req_s = req as f64 * 1e-9;
        self.req_sum_s += req_s;
        self.req_sumsq_s2 += req_s * req_s;
        self.req_min_ns = self.req_min_ns.min(req);
        self.req_max_ns = self.req_max_ns.max(req);
    }

    fn requested_ms(&self) -> serde_json::Value {
        if self.distinct == 0 {
            return serde_json::Value::Null;
        }
        let n = self.distinct as f64;
        let mean = self.req_sum_s / n;
        let var = (self.req_sumsq_s2 / n - mean * mean).max(0.0);
        serde_json::json!({
            "mean": mean * 1e3, "std": var.sqrt() * 1e3,
            "min": self.req_min_ns as f64 * 1e-6, "max": self.req_max_ns as f64 * 1e-6,
        })
    }
}

fn command(seq: u64, t_send_ns: u64) -> CommandSample {
    CommandSample {
        seq,
        t_send_ns,
        x_m_rad: 0.0,
        v_m_rad_s: 0.0,
        energy_in_j: 0.0,
        shim_rx_ns: 0,
        shim_tx_ns: 0,
        requested_delay_ns: 0,
        pc_mode: WirePcMode::Ptdpc.to_wire(),
        flags: 0,
    }
}

/// Plays master, slave and supervisor against the shim of `ns`, on the
/// calling thread (which it pins and raises).
fn drive(ns: &str, rt_req: &RtRequest, send_ns: u64, drain_ns: u64, poll: u64) -> Result<Measured> {
    let node = make_node(ns, &format!("shimfid_bench_{}", std::process::id()))?;
    let cmd_out: Pub<CommandSample> =
        open_publisher(&node, ns, SERVICE_MASTER_TO_SHIM, &ServiceQos::DATA)?;
    let cmd_in: Sub<CommandSample> =
        open_subscriber(&node, ns, SERVICE_SHIM_TO_SLAVE, &ServiceQos::DATA)?;
    let status: Sub<StatusSample> =
        open_subscriber(&node, ns, SERVICE_STATUS, &ServiceQos::STATUS)?;
    let control: Pub<ControlSample> =
        open_publisher(&node, ns, SERVICE_CONTROL, &ServiceQos::CONTROL)?;

    let n = (send_ns / PERIOD_NS) as usize;
    let mut seen = vec![0u8; n];
    let mut m = Measured::new()?;
    let applied = rt::apply(rt_req);
    m.bench_sched = bench::describe_rt(&applied.policy, applied.priority, applied.core);
    m.bench_not_applied = applied.not_applied;

    // The shim beats `Ready` every 20 ms until it gets the start command;
    // by then its ports exist.
    let began = rt::now_ns();
    'ready: loop {
        while let Ok(Some(s)) = status.receive() {
            let st = *s.payload();
            if st.role == Role::Shim.to_wire() && st.state == ProcState::Ready.to_wire() {
                break 'ready;
            }
        }
        if rt::now_ns() - began > READY_TIMEOUT.as_nanos() as u64 {
            bail!("the shim did not report ready within {READY_TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    // Map the shim's ports now, not on the first send/receive.
    let _ = cmd_out.update_connections();
    let _ = cmd_in.update_connections();

    let t0 = rt::now_ns() + START_LEAD_NS;
    let send_end = t0 + n as u64 * PERIOD_NS;
    let end = send_end + drain_ns;
    let sent_start = publish(
        &control,
        ControlSample {
            run_id: t0,
            command: ControlCommand::Start.to_wire(),
            clock_id: protocol::clock::clock_id(),
            start_at_ns: t0,
            // Outlives the drain: the bench stops the shim with SIGINT.
            duration_ns: end - t0 + 2_000_000_000,
            issued_ns: rt::now_ns(),
        },
    );
    if !sent_start {
        bail!("could not publish the start command");
    }
    let _ = rt::sleep_until_ns(t0.saturating_sub(PERIOD_NS));

    let mut k: u64 = 0;
    let mut next_send = t0;
    let mut last_seq = 0u64;
    loop {
        loop {
            match cmd_in.receive() {
                Ok(Some(s)) => {
                    let rx = rt::now_ns();
                    let v = *s.payload();
                    drop(s);
                    m.on_receive(&v, rx, &mut seen, &mut last_seq);
                }
                Ok(None) => break,
                Err(_) => {
                    m.receive_errors += 1;
                    break;
                }
            }
        }
        let now = rt::now_ns();
        // Late slots are sent back to back (catch-up): every sequence number
        // is sent, each stamped with its real send time.
        if (k as usize) < n && now >= next_send {
            let t_send = rt::now_ns();
            if publish(&cmd_out, command(k, t_send)) {
                m.sent += 1;
            } else {
                m.send_errors += 1;
            }
            let late = t_send - next_send;
            m.send_lateness.record(late);
            m.sends_late += u64::from(late > PERIOD_NS);
            k += 1;
            next_send = t0 + k * PERIOD_NS;
            continue;
        }
        if now >= end {
            break;
        }
        let target = if (k as usize) < n {
            next_send.min(now + poll)
        } else {
            now + poll
        };
        let _ = rt::sleep_until_ns(target);
    }
    m.wall_s = (rt::now_ns() - t0) as f64 * 1e-9;
    Ok(m)
}

// ---------------------------------------------------------------- one profile

/// The shim's own view, from its result file.
#[derive(Debug, Default)]
struct ShimView {
    sched: String,
    not_applied: Vec<String>,
    lost_by_model: Option<u64>,
    delivered: Option<u64>,
    in_flight: Option<u64>,
    received: Option<u64>,
    lateness: Option<Percentiles>,
    delay_error: Option<Percentiles>,
}

fn read_shim(dir: &Path) -> Result<ShimView> {
    let r: results::ProcessResult =
        results::read_json(&results::result_path(dir, protocol::Role::Shim, 0, "json"))?;
    let rec = &r.realtime;
    let shim = r.shim.as_ref();
    Ok(ShimView {
        sched: bench::describe_rt(&rec.policy, rec.priority, rec.core),
        not_applied: rec.not_applied.clone(),
        lost_by_model: shim.map(|s| s.forward.lost_by_model),
        delivered: shim.map(|s| s.forward.delivered),
        in_flight: shim.map(|s| s.forward.in_flight),
        received: r.rx.first().map(|h| h.received),
        lateness: shim.map(|s| s.release_lateness.percentiles_us),
        delay_error: shim.map(|s| s.delay_error_forward.percentiles_us),
    })
}

fn stop_shim(child: &mut Child) -> Result<std::process::ExitStatus> {
    if let Some(st) = child.try_wait()? {
        return Ok(st);
    }
    let pid = i32::try_from(child.id()).context("pid")?;
    // SAFETY: kill on our own child's pid; it has not been reaped yet.
    unsafe { libc::kill(pid, libc::SIGINT) };
    let deadline = std::time::Instant::now() + STOP_TIMEOUT;
    while std::time::Instant::now() < deadline {
        if let Some(st) = child.try_wait()? {
            return Ok(st);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill()?;
    let st = child.wait()?;
    bail!("the shim ignored SIGINT for {STOP_TIMEOUT:?} and was killed ({st})")
}

struct Outcome {
    profile: Profile,
    m: Measured,
    shim: Option<ShimView>,
    shim_exit: String,
    files_left: Vec<String>,
}

fn run_profile(
    bin: &Path,
    base_toml: &str,
    p: &Profile,
    index: usize,
    work: &Path,
    send_ns: u64,
    poll: u64,
) -> Result<Outcome> {
    let ns = format!("tp_shimfid_{}_{index}", std::process::id());
    let dir = work.join(p.name);
    let results = dir.join("results");
    std::fs::create_dir_all(&results)?;
    let text = experiment_toml(base_toml, p)?;
    let cfg_path = dir.join("experiment.toml");
    std::fs::write(&cfg_path, &text)?;
    let exp = config::Experiment::parse(&text, &cfg_path.display().to_string(), &dir)
        .map_err(|e| anyhow!("{e}"))?;
    let r = &exp.realtime;
    let cores = bench::online_cpus();
    let rt_req = RtRequest {
        core: r.master_core.filter(|c| *c < cores),
        priority: Some(r.master_priority),
        mlockall: r.mlockall,
        prefault_stack_kib: r.prefault_stack_kib,
    };

    // Spawned from this (unpinned, SCHED_OTHER) thread, so the shim does not
    // inherit the driver thread's single-core mask and can pin to its own.
    let stderr_path = dir.join("shim.stderr");
    let mut child = Command::new(bin)
        .arg("shim")
        .arg("--config")
        .arg(&cfg_path)
        .args(["--namespace", &ns, "--pc", "ptdpc", "--result-dir"])
        .arg(&results)
        .stdout(Stdio::from(File::create(dir.join("shim.stdout"))?))
        .stderr(Stdio::from(File::create(&stderr_path)?))
        .spawn()
        .with_context(|| format!("spawning {}", bin.display()))?;

    let driven = std::thread::scope(|s| {
        s.spawn(|| drive(&ns, &rt_req, send_ns, p.drain_ns, poll))
            .join()
            .map_err(|_| anyhow!("driver thread panicked"))?
    });
    let exit = stop_shim(&mut child);
    let files_left = bench::cleanup_namespace(&ns);
    let stderr = std::fs::read_to_string(&stderr_path).unwrap_or_default();
    let m = match driven {
        Ok(m) => m,
        Err(e) => bail!("{e:#}; shim stderr:\n{stderr}"),
    };
    let shim_exit = match exit {
        Ok(st) => st.to_string(),
        Err(e) => format!("{e:#}"),
    };
    let shim = match read_shim(&results) {
        Ok(v) => Some(v),
        Err(e) => {
            eprintln!("{}: shim result unreadable: {e:#}\n{stderr}", p.name);
            None
        }
    };
    Ok(Outcome {
        profile: p.clone(),
        m,
        shim,
        shim_exit,
        files_left,
    })
}

// ---------------------------------------------------------------- report

fn loss_json(o: &Outcome) -> (serde_json::Value, bool) {
    let m = &o.m;
    let lost = m.sent.saturating_sub(m.distinct);
    let measured = if m.sent > 0 {
        lost as f64 / m.sent as f64
    } else {
        f64::NAN
    };
    let (lo, hi) = wilson(lost, m.sent, Z99);
    let p0 = o.profile.loss_p;
    let within = p0 >= lo && p0 <= hi;
    let band = Z99 * (p0 * (1.0 - p0) / m.sent.max(1) as f64).sqrt();
    let by_model = o.shim.as_ref().and_then(|s| s.lost_by_model);
    let in_flight = o.shim.as_ref().and_then(|s| s.in_flight);
    // Sent but neither received nor dropped by the model nor still held.
    let unexplained = by_model
        .zip(in_flight)
        .map(|(l, f)| lost as i64 - l as i64 - f as i64);
    (
        serde_json::json!({
            "configured": p0,
            "measured": measured,
            "sent": m.sent,
            "lost": lost,
            "ci99_low": lo,
            "ci99_high": hi,
            "ci_method": "Wilson score interval of the measured rate, z = 2.5758",
            "within_ci": within,
            "accept99_low": (p0 - band).max(0.0),
            "accept99_high": (p0 + band).min(1.0),
            "shim_lost_by_model": by_model,
            "shim_in_flight_at_stop": in_flight,
            "unexplained": unexplained,
        }),
        within,
    )
}

fn f2(v: f64) -> String {
    format!("{v:.1}")
}

fn main_inner(quick: bool) -> Result<()> {
    let send_ns: u64 = if quick { 2_000_000_000 } else { 8_000_000_000 };
    let poll = poll_ns().max(1_000);
    let bin = bench::telepass_binary()?;
    let base_path = testkit::preset("deterministic");
    let base_toml = std::fs::read_to_string(&base_path)
        .with_context(|| format!("reading {}", base_path.display()))?;
    let work = std::env::temp_dir().join(format!("telepass-shimfid-{}", std::process::id()));
    println!(
        "shim_fidelity: {} s of 1 kHz commands per profile, receiver polls every {} µs",
        send_ns / 1_000_000_000,
        poll / 1_000
    );
    println!("binary: {}", bin.display());

    let (outcomes, failed) = run_profiles(&bin, &base_toml, &work, send_ns, poll);
    let _ = std::fs::remove_dir_all(&work);
    let (bench_sched, shim_sched) = print_sched(&outcomes);

    print_header();
    let dir = bench::out_dir()?;
    let start = SystemTime::now();
    let report = report_profiles(&outcomes, &dir, start)?;
    print_oddities(&outcomes);
    let t = Targets::check(&report, !outcomes.is_empty(), poll);

    let json = serde_json::json!({
        "bench": "shim_fidelity",
        "quick": quick,
        "send_s_per_profile": send_ns as f64 * 1e-9,
        "receiver_poll_us": poll / 1000,
        "paths": report.paths,
        "targets": {
            "release_error_p99_under_50us": { "worst_p99_us": report.worst_rel_p99, "met": t.rel_met },
            "delivered_error_p99_under_50us": { "worst_p99_us": report.worst_dlv_p99, "met": t.dlv_met },
            "loss_within_ci99": { "met": t.loss_met },
        },
        "definitions": {
            "error_us": "receiver arrival (poll stamp) − t_send_ns − requested_delay_ns",
            "shim_error_us": "shim_tx_ns − t_send_ns − requested_delay_ns (release error)",
            "release_lateness_us": "the shim's own histogram: shim_tx − scheduled release (its result file)",
            "loss": "1 − distinct seqs received / sent; 99 % Wilson score interval",
        },
        "failed": failed,
        "binary": bin.display().to_string(),
        "machine": bench::machine(serde_json::json!({"bench_sched": &bench_sched, "shim_sched": &shim_sched})),
        "date": bench::utc_now(),
    });
    let out = dir.join("shim_fidelity.json");
    std::fs::write(&out, serde_json::to_string_pretty(&json)? + "\n")?;
    println!("wrote {} and shim_fidelity_<profile>.hlog", out.display());
    if !failed.is_empty() {
        bail!("profiles failed: {}", failed.join(", "));
    }
    Ok(())
}

/// Every profile in turn; a failed one is reported and named in the
/// second list.
fn run_profiles(
    bin: &Path,
    base_toml: &str,
    work: &Path,
    send_ns: u64,
    poll: u64,
) -> (Vec<Outcome>, Vec<&'static str>) {
    let mut outcomes = Vec::new();
    let mut failed = Vec::new();
    for (i, p) in profiles().iter().enumerate() {
        match run_profile(bin, base_toml, p, i, work, send_ns, poll) {
            Ok(o) => outcomes.push(o),
            Err(e) => {
                eprintln!("{}: FAILED: {e:#}", p.name);
                failed.push(p.name);
            }
        }
    }
    (outcomes, failed)
}

/// Prints how the bench thread and the shim were scheduled (from the first
/// outcome that says) and what was not applied; returns both descriptions.
fn print_sched(outcomes: &[Outcome]) -> (String, String) {
    let bench_sched = outcomes
        .first()
        .map(|o| o.m.bench_sched.clone())
        .unwrap_or_default();
    let shim_sched = outcomes
        .iter()
        .find_map(|o| o.shim.as_ref().map(|s| s.sched.clone()))
        .unwrap_or_default();
    println!("bench (master+slave) thread: {bench_sched}; shim: {shim_sched}");
    if let Some(o) = outcomes.first() {
        for w in &o.m.bench_not_applied {
            println!("  bench not applied: {w}");
        }
        for w in o.shim.iter().flat_map(|s| &s.not_applied) {
            println!("  shim not applied: {w}");
        }
    }
    (bench_sched, shim_sched)
}

fn print_header() {
    println!(
        "\n{:<20} {:>6} | {:>7} {:>7} {:>8} | {:>7} {:>7} {:>8} | {:>7} {:>8} | {:>6} {:>7} {:>17} {:>4}",
        "profile (µs)",
        "n",
        "dlv p50",
        "p99",
        "max",
        "rel p50",
        "p99",
        "max",
        "late99",
        "max",
        "loss",
        "meas",
        "99% CI (Wilson)",
        "in?"
    );
}

/// The profiles' JSON entries and the worst figures over them.
struct Report {
    paths: serde_json::Map<String, serde_json::Value>,
    worst_rel_p99: f64,
    worst_dlv_p99: f64,
    all_within: bool,
}

/// One table row, one JSON entry and one `.hlog` per profile.
fn report_profiles(outcomes: &[Outcome], dir: &Path, start: SystemTime) -> Result<Report> {
    let mut report = Report {
        paths: serde_json::Map::new(),
        worst_rel_p99: 0.0_f64,
        worst_dlv_p99: 0.0_f64,
        all_within: true,
    };
    for o in outcomes {
        let m = &o.m;
        let (d, r) = (m.delivered_err.summary_us(), m.shim_err.summary_us());
        let late = o.shim.as_ref().and_then(|s| s.lateness);
        let (loss, within) = loss_json(o);
        report.all_within &= within;
        report.worst_rel_p99 = report.worst_rel_p99.max(r.p99);
        report.worst_dlv_p99 = report.worst_dlv_p99.max(d.p99);
        print_row(o, &d, &r, late, &loss, within);
        report
            .paths
            .insert(o.profile.name.into(), profile_json(o, &d, &r, late, loss));
        write_hlog(o, dir, start)?;
    }
    Ok(report)
}

/// The profile's row of the table: delivered and release error, the shim's
/// release lateness, configured and measured loss with its interval.
fn print_row(
    o: &Outcome,
    d: &Percentiles,
    r: &Percentiles,
    late: Option<Percentiles>,
    loss: &serde_json::Value,
    within: bool,
) {
    let m = &o.m;
    let lo = loss["ci99_low"].as_f64().unwrap_or(f64::NAN);
    let hi = loss["ci99_high"].as_f64().unwrap_or(f64::NAN);
    let meas = loss["measured"].as_f64().unwrap_or(f64::NAN);
    println!(
        "{:<20} {:>6} | {:>7} {:>7} {:>8} | {:>7} {:>7} {:>8} | {:>7} {:>8} | {:>5.2}% {:>6.3}% [{:>6.3}%,{:>6.3}%] {:>4}",
        o.profile.name,
        m.distinct,
        f2(d.p50),
        f2(d.p99),
        f2(d.max),
        f2(r.p50),
        f2(r.p99),
        f2(r.max),
        late.map_or("-".into(), |l| f2(l.p99)),
        late.map_or("-".into(), |l| f2(l.max)),
        o.profile.loss_p * 100.0,
        meas * 100.0,
        lo * 100.0,
        hi * 100.0,
        if within { "yes" } else { "NO" }
    );
}

/// The profile's entry under `paths` in the JSON.
fn profile_json(
    o: &Outcome,
    d: &Percentiles,
    r: &Percentiles,
    late: Option<Percentiles>,
    loss: serde_json::Value,
) -> serde_json::Value {
    let m = &o.m;
    let shim_json = o.shim.as_ref().map(|s| {
        serde_json::json!({
            "sched": s.sched,
            "not_applied": s.not_applied,
            "received": s.received,
            "delivered": s.delivered,
            "delay_error_us": s.delay_error.as_ref().map(bench::pcts_json),
        })
    });
    serde_json::json!({
        "link": o.profile.describe,
        "samples": m.distinct,
        "sent": m.sent,
        "error_us": bench::pcts_json(d),
        "shim_error_us": bench::pcts_json(r),
        "release_lateness_us": late.as_ref().map(bench::pcts_json),
        "shim_to_receiver_us": bench::pcts_json(&m.hop.summary_us()),
        "send_to_shim_rx_us": bench::pcts_json(&m.shim_rx_wait.summary_us()),
        "send_lateness_us": bench::pcts_json(&m.send_lateness.summary_us()),
        "requested_delay_ms": m.requested_ms(),
        "loss": loss,
        "early_delivered": m.early_delivered,
        "early_released": m.early_released,
        "duplicates": m.duplicates,
        "reordered": m.reordered,
        "foreign": m.foreign,
        "send_errors": m.send_errors,
        "sends_late_over_1_period": m.sends_late,
        "receive_errors": m.receive_errors,
        "saturated": m.delivered_err.saturated() + m.shim_err.saturated(),
        "shim": shim_json,
        "shim_exit": o.shim_exit,
        "iceoryx2_files_left": o.files_left,
        "bench_sched": m.bench_sched,
        "wall_s": m.wall_s,
    })
}

/// `shim_fidelity_<profile>.hlog`: one interval per histogram.
fn write_hlog(o: &Outcome, dir: &Path, start: SystemTime) -> Result<()> {
    let m = &o.m;
    let mut w = HlogWriter::new(
        dir.join(format!("shim_fidelity_{}.hlog", o.profile.name)),
        start,
    )?;
    for h in [
        &m.delivered_err,
        &m.shim_err,
        &m.hop,
        &m.shim_rx_wait,
        &m.send_lateness,
    ] {
        w.write_interval(h, 0.0, m.wall_s.max(0.0), Some(h.name()))?;
    }
    w.flush()?;
    Ok(())
}

/// Profiles where something that should not happen did (early, duplicate
/// or foreign samples, send or receive errors, iceoryx2 files left).
fn print_oddities(outcomes: &[Outcome]) {
    for o in outcomes {
        let m = &o.m;
        let odd = m.early_delivered
            + m.early_released
            + m.duplicates
            + m.foreign
            + m.send_errors
            + m.receive_errors;
        if odd > 0 || !o.files_left.is_empty() {
            println!(
                "{}: early {} / {} (delivered / released), {} duplicates, {} foreign, {} send \
                 and {} receive errors, {} iceoryx2 files left",
                o.profile.name,
                m.early_delivered,
                m.early_released,
                m.duplicates,
                m.foreign,
                m.send_errors,
                m.receive_errors,
                o.files_left.len()
            );
            for f in &o.files_left {
                println!("  left (removed now): {f}");
            }
        }
    }
}

/// Targets (figures, not assertions), none met without an outcome.
struct Targets {
    rel_met: bool,
    dlv_met: bool,
    loss_met: bool,
}

impl Targets {
    /// Checks and prints the targets; `any`: some profile ran.
    fn check(report: &Report, any: bool, poll: u64) -> Self {
        let (worst_rel_p99, worst_dlv_p99) = (report.worst_rel_p99, report.worst_dlv_p99);
        let rel_met = any && worst_rel_p99 < 50.0;
        let dlv_met = any && worst_dlv_p99 < 50.0;
        let loss_met = any && report.all_within;
        println!(
            "\ncolumns: dlv = receiver arrival − t_send − requested; rel = shim_tx − t_send − requested; \
             late = the shim's own release-lateness histogram"
        );
        println!("targets:");
        println!(
            "  release error p99 < 50 µs (worst profile {worst_rel_p99:.1} µs) → {}",
            if rel_met { "met" } else { "NOT met" }
        );
        println!(
            "  (delivered error incl. the shim→slave hop and ≤ {} µs polling: worst p99 {worst_dlv_p99:.1} µs → {})",
            poll / 1000,
            if dlv_met {
                "under 50 µs"
            } else {
                "over 50 µs"
            }
        );
        println!(
            "  measured loss inside the 99 % Wilson interval for every profile → {}",
            if loss_met { "met" } else { "NOT met" }
        );
        Self {
            rel_met,
            dlv_met,
            loss_met,
        }
    }
}

fn main() {
    if let Err(e) = main_inner(std::env::args().any(|a| a == "--quick")) {
        eprintln!("shim_fidelity: {e:#}");
        std::process::exit(1);
    }
}
