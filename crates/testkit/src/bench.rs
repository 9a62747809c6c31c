//! What the harness-less benches share: machine facts, the telepass
//! binary, the output folder, cyclictest (run and parsed) with its per-µs
//! histogram, stress-ng, and small formatters.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::SystemTime;

use anyhow::{Context as _, Result, bail};
use rt::{LatencyHistogram, Percentiles};
use serde_json::{Value, json};

/// cyclictest `-h`: per-µs buckets up to 10 ms; above that a sample is an overflow.
pub const HIST_MAX_US: usize = 10_000;
/// ns-resolution histograms (hlog) clamp at 100 s.
pub const HDR_MAX_NS: u64 = 100_000_000_000;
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

/// A sysfs/procfs file's trimmed contents, or "" when unreadable.
pub fn read_trim(path: &str) -> String {
    std::fs::read_to_string(path)
        .map(|s| s.trim().to_owned())
        .unwrap_or_default()
}

/// Online CPUs (not the calling thread's mask, which pinning narrows).
pub fn online_cpus() -> usize {
    // SAFETY: sysconf takes a constant and has no other effect.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).unwrap_or(1).max(1)
}

/// UTC ISO-8601 from the system clock (days-to-civil, Howard Hinnant).
pub fn utc_now() -> String {
    let secs = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Removes what a telepass namespace left behind (dead nodes, then, once no
/// node is listed, its management segment and prefixed files) and returns
/// the files that were still there before, for the bench's JSON.
pub fn cleanup_namespace(ns: &str) -> Vec<String> {
    let left = protocol::namespace_leftovers(ns)
        .unwrap_or_default()
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let _ = protocol::cleanup_namespace(ns);
    left
}

/// `target/telepass-bench`, created.
pub fn out_dir() -> Result<PathBuf> {
    let d = crate::root().join("target/telepass-bench");
    std::fs::create_dir_all(&d).with_context(|| format!("create {}", d.display()))?;
    Ok(d)
}

/// The machine a figure was measured on; `extra` adds the bench's own keys.
pub fn machine(extra: Value) -> Value {
    let cpu = read_trim("/proc/cpuinfo")
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .map(|s| s.trim().to_owned())
        .unwrap_or_default();
    let mut m = json!({
        "hostname": read_trim("/proc/sys/kernel/hostname"),
        "kernel": read_trim("/proc/sys/kernel/osrelease"),
        "kernel_version": read_trim("/proc/sys/kernel/version"),
        "cpu": cpu,
        "cpus": online_cpus(),
        "preempt_rt": Path::new("/sys/kernel/realtime").exists(),
        "loadavg": read_trim("/proc/loadavg"),
        // Only the boot parameters that shape real-time behaviour.
        "rt_boot_params": read_trim("/proc/cmdline")
            .split_whitespace()
            .filter(|t| RT_BOOT_PARAMS.iter().any(|p| t.starts_with(p)))
            .collect::<Vec<_>>()
            .join(" "),
    });
    if let (Value::Object(m), Value::Object(e)) = (&mut m, extra) {
        m.extend(e);
    }
    m
}

/// "SCHED_FIFO prio 80 core 1".
pub fn describe_rt(policy: &str, priority: Option<u8>, core: Option<usize>) -> String {
    format!(
        "{policy} prio {} core {}",
        priority.map_or("-".into(), |p| p.to_string()),
        core.map_or("-".into(), |c| c.to_string())
    )
}

pub fn pcts_json(p: &Percentiles) -> Value {
    json!({
        "p50": p.p50, "p99": p.p99, "p999": p.p999, "max": p.max, "mean": p.mean, "count": p.count
    })
}

/// The telepass binary the bench runs (built by `cargo bench` beside the
/// bench; `TELEPASS_BIN` overrides).
pub fn telepass_binary() -> Result<PathBuf> {
    if let Some(p) = crate::find_binary() {
        return Ok(p);
    }
    println!("telepass binary not found: running cargo build --release --bin telepass");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let status = Command::new(cargo)
        .args(["build", "--release", "--bin", "telepass"])
        .current_dir(crate::root())
        .status()
        .context("cargo build")?;
    if !status.success() {
        bail!("cargo build --release failed: {status}");
    }
    crate::find_binary().context("telepass binary still not found after cargo build --release")
}

pub fn cmd_out(cmd: &str, args: &[&str]) -> Option<String> {
    let out = Command::new(cmd).args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

pub fn has_cmd(name: &str) -> bool {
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

/// Per-µs latency histogram with cyclictest's layout: buckets `0..=HIST_MAX_US`, overflows.
#[derive(Debug, Clone)]
pub struct UsHist {
    pub buckets: Vec<u64>,
    pub overflows: u64,
    pub min_us: u64,
    pub max_us: u64,
}

impl Default for UsHist {
    fn default() -> Self {
        Self::new()
    }
}

impl UsHist {
    pub fn new() -> Self {
        Self {
            buckets: vec![0; HIST_MAX_US + 1],
            overflows: 0,
            min_us: u64::MAX,
            max_us: 0,
        }
    }

    #[inline]
    pub fn record(&mut self, us: u64) {
        match self.buckets.get_mut(us as usize) {
            Some(b) => *b += 1,
            None => self.overflows += 1,
        }
        self.min_us = self.min_us.min(us);
        self.max_us = self.max_us.max(us);
    }

    pub fn merge(&mut self, other: &UsHist) {
        for (a, b) in self.buckets.iter_mut().zip(&other.buckets) {
            *a += b;
        }
        self.overflows += other.overflows;
        self.min_us = self.min_us.min(other.min_us);
        self.max_us = self.max_us.max(other.max_us);
    }

    pub fn count(&self) -> u64 {
        self.buckets.iter().sum::<u64>() + self.overflows
    }

    /// Samples at or beyond one period late: the cycle ran into the next deadline.
    pub fn late_ge(&self, us: u64) -> u64 {
        self.buckets.iter().skip(us as usize).sum::<u64>() + self.overflows
    }

    /// Smallest bucket whose cumulative count reaches `q·N` (HdrHistogram's definition); a
    /// quantile that falls among the overflows is reported as the maximum.
    pub fn quantile_us(&self, q: f64) -> Option<u64> {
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

    pub fn summary(&self) -> Value {
        let q = |q| self.quantile_us(q);
        json!({
            "p50": q(0.5), "p99": q(0.99), "p999": q(0.999),
            "max": (self.count() > 0).then_some(self.max_us),
            "min": (self.count() > 0).then_some(self.min_us),
        })
    }

    /// The same samples as ns values (bucket floor), for the `.hlog`.
    pub fn to_hdr(&self, name: &str) -> Result<LatencyHistogram> {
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

impl UsHist {
    /// A ns histogram (e.g. a process's wake-up latency) truncated to whole
    /// µs as cyclictest reports them, so both come out of one function.
    pub fn from_ns_buckets(buckets: &[[u64; 2]]) -> Self {
        let mut h = Self::new();
        for [v, n] in buckets {
            let us = v / 1_000;
            match h.buckets.get_mut(us as usize) {
                Some(b) => *b += n,
                None => h.overflows += n,
            }
            if *n > 0 {
                h.min_us = h.min_us.min(us);
                h.max_us = h.max_us.max(us);
            }
        }
        h
    }
}

/// cyclictest's output, parsed.
#[derive(Debug)]
pub struct CtRound {
    pub us: UsHist,
    pub total: u64,
}

/// `cyclictest -m -p PRIO -i INTERVAL -a CORE -t 1 -h MAX -q` plus the run length.
pub fn cyclictest_args(
    priority: u8,
    core: usize,
    interval_us: u64,
    length: &[&str],
    pm_qos: bool,
) -> Vec<String> {
    let p = priority.to_string();
    let i = interval_us.to_string();
    let c = core.to_string();
    let h = HIST_MAX_US.to_string();
    let mut a: Vec<String> = [
        "-m", "-p", &p, "-i", &i, "-a", &c, "-t", "1", "-h", &h, "-q",
    ]
    .iter()
    .map(|x| x.to_string())
    .collect();
    a.extend(length.iter().map(|x| x.to_string()));
    if !pm_qos {
        a.push("--laptop".into());
    }
    a
}

/// Starts cyclictest with `args`; [`finish_cyclictest`] waits and parses.
pub fn spawn_cyclictest(args: &[String]) -> Result<Child> {
    Command::new("cyclictest")
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("run cyclictest")
}

pub fn finish_cyclictest(child: Child) -> Result<CtRound> {
    let out = child.wait_with_output().context("wait for cyclictest")?;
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
pub fn parse_cyclictest(text: &str) -> Result<CtRound> {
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
#[derive(Debug)]
pub struct Stress(Child);

impl Stress {
    pub fn start(cpu: usize, timeout_s: u64) -> Result<Self> {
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

/// User-space SCHED_FIFO/RR threads of other processes ("pid/tid comm FIFO prio cpu N"):
/// on a shared machine they compete with both loops and explain outliers.
pub fn foreign_rt_threads() -> Vec<String> {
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

/// CPU time a process has used so far (user + system, all its threads),
/// from `/proc/PID/stat`, in seconds; None when it is gone.
pub fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // After the command name, which may hold spaces and parentheses.
    let rest = &stat[stat.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are fields 14 and 15 of stat(5); `rest` starts at 3.
    let ticks: u64 = fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
    // SAFETY: sysconf takes a constant and has no other effect.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    Some(ticks as f64 / hz)
}
