//! `telepass rt-check`: is this machine fit for a 1 kHz loop, and what exactly to change if not.
//!
//! Design: every fact is gathered once into a [`Probe`] (files read relative to a root
//! directory, plus a few syscalls), and the judgement is a pure function of it. Tests feed a
//! fake root so each verdict and fix is checked without needing a PREEMPT_RT box. A missing file
//! never fails the check: its value reads "unavailable", and it counts as a shortfall only where
//! the absence hides something that matters.

use std::path::PathBuf;

/// SCHED_FIFO priority the checks assume when none is given (the master's default).
pub const DEFAULT_REQUIRED_PRIORITY: u8 = 80;

const CAP_IPC_LOCK: u32 = 14;
const CAP_SYS_NICE: u32 = 23;
/// Clocksources read through the vDSO (no syscall per `clock_gettime`).
const FAST_CLOCKSOURCES: [&str; 4] = [
    "tsc",
    "arch_sys_counter",
    "kvm-clock",
    "hyperv_clocksource_tsc_page",
];

/// One line of the report.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct RtCheckItem {
    pub name: String,
    pub value: String,
    pub ok: bool,
    /// The concrete command or setting that removes the shortfall (None when `ok`).
    pub fix: Option<String>,
}

/// The whole environment check.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct RtCheckReport {
    pub required_priority: u8,
    pub items: Vec<RtCheckItem>,
    pub all_ok: bool,
}

/// Check this machine for a loop at [`DEFAULT_REQUIRED_PRIORITY`].
pub fn rt_check() -> RtCheckReport {
    rt_check_for(DEFAULT_REQUIRED_PRIORITY)
}

/// Check this machine for a loop at SCHED_FIFO `required_priority`.
pub fn rt_check_for(required_priority: u8) -> RtCheckReport {
    evaluate(&Probe::system(), required_priority)
}

/// Facts that do not come from files under the root.
#[derive(Debug, Clone)]
pub(crate) struct Probe {
    pub root: PathBuf,
    pub uname_release: Option<String>,
    pub uname_version: Option<String>,
    pub euid: u32,
    /// (soft, hard), None = unlimited; outer None = getrlimit failed.
    pub rtprio: Option<(Option<u64>, Option<u64>)>,
    pub memlock_bytes: Option<(Option<u64>, Option<u64>)>,
    pub online_cpus: Option<usize>,
}

impl Probe {
    fn system() -> Self {
        let (release, version) = uname();
        // SAFETY: geteuid cannot fail.
        let euid = unsafe { libc::geteuid() };
        // SAFETY: sysconf takes a name only.
        let online = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
        Self {
            root: PathBuf::from("/"),
            uname_release: release,
            uname_version: version,
            euid,
            rtprio: crate::sched::rlimit_rtprio(),
            memlock_bytes: crate::sched::rlimit_memlock(),
            online_cpus: usize::try_from(online).ok().filter(|&n| n > 0),
        }
    }

    fn path(&self, abs: &str) -> PathBuf {
        self.root.join(abs.trim_start_matches('/'))
    }

    fn read(&self, abs: &str) -> Option<String> {
        std::fs::read_to_string(self.path(abs))
            .ok()
            .map(|s| s.trim().to_string())
    }
}

fn uname() -> (Option<String>, Option<String>) {
    // SAFETY: zeroed utsname is a valid out-parameter; on success its fields are
    // NUL-terminated C strings.
    unsafe {
        let mut u: libc::utsname = std::mem::zeroed();
        if libc::uname(&mut u) != 0 {
            return (None, None);
        }
        let s = |f: &[libc::c_char]| {
            std::ffi::CStr::from_ptr(f.as_ptr())
                .to_string_lossy()
                .into_owned()
        };
        (Some(s(&u.release)), Some(s(&u.version)))
    }
}

const UNAVAILABLE: &str = "unavailable";

fn item(name: &str, value: String, ok: bool, fix: impl Into<String>) -> RtCheckItem {
    RtCheckItem {
        name: name.to_string(),
        value,
        ok,
        fix: (!ok).then(|| fix.into()),
    }
}

pub(crate) fn evaluate(p: &Probe, required_priority: u8) -> RtCheckReport {
    let caps = capabilities(p);
    let last_cpu = p.online_cpus.map_or(1, |n| n.saturating_sub(1).max(1));
    let items = vec![
        check_preempt_rt(p),
        check_privileges(p, caps, required_priority),
        check_rtprio(p, caps, required_priority),
        check_memlock(p, caps),
        check_rt_throttling(p),
        check_governor(p),
        check_isolated(p, last_cpu),
        check_nohz_full(p, last_cpu),
        check_irq_affinity(p, last_cpu),
        check_smt(p),
        check_cpus(p),
        check_clocksource(p),
    ];
    let all_ok = items.iter().all(|i| i.ok);
    RtCheckReport {
        required_priority,
        items,
        all_ok,
    }
}

/// (CAP_SYS_NICE, CAP_IPC_LOCK) in the effective set; None if /proc/self/status is unreadable.
fn capabilities(p: &Probe) -> Option<(bool, bool)> {
    let status = p.read("/proc/self/status")?;
    let hex = status
        .lines()
        .find_map(|l| l.strip_prefix("CapEff:"))?
        .trim();
    let eff = u64::from_str_radix(hex, 16).ok()?;
    Some((eff >> CAP_SYS_NICE & 1 == 1, eff >> CAP_IPC_LOCK & 1 == 1))
}

fn check_preempt_rt(p: &Probe) -> RtCheckItem {
    let version = p.uname_version.as_deref().unwrap_or("");
    let release = p.uname_release.as_deref().unwrap_or("");
    let by_uname = version.contains("PREEMPT_RT") || version.contains("PREEMPT RT");
    let by_sysfs = p.read("/sys/kernel/realtime").as_deref() == Some("1");
    let by_config = !release.is_empty()
        && p.read(&format!("/boot/config-{release}"))
            .is_some_and(|c| c.lines().any(|l| l.trim() == "CONFIG_PREEMPT_RT=y"));
    let ok = by_uname || by_sysfs || by_config;
    let value = if ok {
        let how = if by_uname {
            "uname -v"
        } else if by_sysfs {
            "/sys/kernel/realtime"
        } else {
            "kernel config"
        };
        format!("yes ({how}: {release})")
    } else if p.uname_version.is_none() {
        UNAVAILABLE.to_string()
    } else {
        format!("no ({release} {version})")
    };
    item(
        "PREEMPT_RT kernel",
        value,
        ok,
        "install a PREEMPT_RT kernel (Debian: apt install linux-image-rt-amd64; Ubuntu: pro \
         enable realtime-kernel) and reboot into it",
    )
}

fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

fn rtprio_suffices(p: &Probe, required: u8) -> bool {
    matches!(p.rtprio, Some((soft, _)) if soft.is_none_or(|s| s >= u64::from(required)))
}

fn memlock_suffices(p: &Probe) -> bool {
    matches!(p.memlock_bytes, Some((None, _)))
}

fn check_privileges(p: &Probe, caps: Option<(bool, bool)>, required: u8) -> RtCheckItem {
    let (nice, lock) = caps.unwrap_or((false, false));
    let caps_text = match caps {
        Some(_) => format!(
            "CAP_SYS_NICE {}, CAP_IPC_LOCK {}",
            yes_no(nice),
            yes_no(lock)
        ),
        None => format!("capabilities {UNAVAILABLE}"),
    };
    let ok = (nice || rtprio_suffices(p, required)) && (lock || memlock_suffices(p));
    item(
        "privileges",
        format!(
            "euid {} ({}), {caps_text}",
            p.euid,
            if p.euid == 0 { "root" } else { "not root" }
        ),
        ok,
        "run as root (sudo), or raise RLIMIT_RTPRIO and RLIMIT_MEMLOCK as below",
    )
}

fn check_rtprio(p: &Probe, caps: Option<(bool, bool)>, required: u8) -> RtCheckItem {
    use crate::sched::fmt_limit;
    let nice = caps.is_some_and(|c| c.0);
    let (value, ok) = match p.rtprio {
        Some((soft, hard)) => {
            let mut v = format!("soft {}, hard {}", fmt_limit(soft), fmt_limit(hard));
            if nice {
                v.push_str(" (CAP_SYS_NICE bypasses it)");
            }
            (v, nice || rtprio_suffices(p, required))
        }
        None => (UNAVAILABLE.to_string(), nice),
    };
    item(
        "RLIMIT_RTPRIO",
        value,
        ok,
        "ulimit -r 99 or /etc/security/limits.conf: @realtime - rtprio 99 (then log in again)",
    )
}

fn check_memlock(p: &Probe, caps: Option<(bool, bool)>) -> RtCheckItem {
    let lock = caps.is_some_and(|c| c.1);
    let kib =
        |v: Option<u64>| v.map_or_else(|| "unlimited".to_string(), |b| format!("{} KiB", b / 1024));
    let (value, ok) = match p.memlock_bytes {
        Some((soft, hard)) => {
            let mut v = format!("soft {}, hard {}", kib(soft), kib(hard));
            if lock {
                v.push_str(" (CAP_IPC_LOCK bypasses it)");
            }
            (v, lock || memlock_suffices(p))
        }
        None => (UNAVAILABLE.to_string(), lock),
    };
    item(
        "RLIMIT_MEMLOCK",
        value,
        ok,
        "ulimit -l unlimited or /etc/security/limits.conf: @realtime - memlock unlimited",
    )
}

fn check_rt_throttling(p: &Probe) -> RtCheckItem {
    let fix = "echo -1 > /proc/sys/kernel/sched_rt_runtime_us (or sysctl -w kernel.sched_rt_runtime_us=-1)";
    let runtime = p
        .read("/proc/sys/kernel/sched_rt_runtime_us")
        .and_then(|s| s.parse::<i64>().ok());
    let (value, ok) = match runtime {
        Some(-1) => ("-1 (unlimited)".to_string(), true),
        Some(us) => {
            let period = p
                .read("/proc/sys/kernel/sched_rt_period_us")
                .and_then(|s| s.parse::<i64>().ok())
                .filter(|&v| v > 0)
                .unwrap_or(1_000_000);
            let pct = us as f64 * 100.0 / period as f64;
            (
                format!("{us} µs per {period} µs (RT tasks throttled at {pct:.1}%)"),
                false,
            )
        }
        None => (UNAVAILABLE.to_string(), false),
    };
    item("RT throttling (sched_rt_runtime_us)", value, ok, fix)
}

/// Indices of the CPUs listed under /sys/devices/system/cpu, sorted.
fn cpu_indices(p: &Probe) -> Vec<usize> {
    let Ok(dir) = std::fs::read_dir(p.path("/sys/devices/system/cpu")) else {
        return Vec::new();
    };
    let mut cpus: Vec<usize> = dir
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name();
            name.to_str()?.strip_prefix("cpu")?.parse().ok()
        })
        .collect();
    cpus.sort_unstable();
    cpus
}

fn check_governor(p: &Probe) -> RtCheckItem {
    let governors: Vec<(usize, String)> = cpu_indices(p)
        .into_iter()
        .filter_map(|c| {
            p.read(&format!(
                "/sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor"
            ))
            .map(|g| (c, g))
        })
        .collect();
    let (value, ok) = if governors.is_empty() {
        // No cpufreq interface (typical in a VM): the host or firmware owns the clock.
        (
            format!("{UNAVAILABLE} (no cpufreq: VM or fixed clock)"),
            true,
        )
    } else {
        let v = governors
            .iter()
            .map(|(c, g)| format!("cpu{c}={g}"))
            .collect::<Vec<_>>()
            .join(" ");
        (v, governors.iter().all(|(_, g)| g == "performance"))
    };
    item(
        "CPU frequency governor",
        value,
        ok,
        "cpupower frequency-set -g performance (or echo performance | tee \
         /sys/devices/system/cpu/cpu*/cpufreq/scaling_governor)",
    )
}

/// A sysfs CPU list: None if the file is missing, Some("") if it lists no CPU.
fn cpu_list(p: &Probe, abs: &str) -> Option<String> {
    p.read(abs)
        .map(|s| if s == "(null)" { String::new() } else { s })
}

fn check_isolated(p: &Probe, cpu: usize) -> RtCheckItem {
    let (value, ok) = match cpu_list(p, "/sys/devices/system/cpu/isolated") {
        Some(l) if !l.is_empty() => (l, true),
        Some(_) => ("none".to_string(), false),
        None => (UNAVAILABLE.to_string(), false),
    };
    item(
        "isolated CPUs",
        value,
        ok,
        format!(
            "boot with isolcpus={cpu} nohz_full={cpu} rcu_nocbs={cpu} and pin the master to \
             CPU {cpu}"
        ),
    )
}

fn check_nohz_full(p: &Probe, cpu: usize) -> RtCheckItem {
    let (value, ok) = match cpu_list(p, "/sys/devices/system/cpu/nohz_full") {
        Some(l) if !l.is_empty() => (l, true),
        Some(_) => ("none".to_string(), false),
        None => (
            format!("{UNAVAILABLE} (kernel without CONFIG_NO_HZ_FULL?)"),
            false,
        ),
    };
    item(
        "nohz_full CPUs",
        value,
        ok,
        format!("boot with nohz_full={cpu} rcu_nocbs={cpu} (needs CONFIG_NO_HZ_FULL=y)"),
    )
}

/// Whether the CPU list `list` ("0-1,3") contains `cpu`.
fn list_has(list: &str, cpu: usize) -> bool {
    list.split(',').any(|part| match part.trim().split_once('-') {
        Some((a, b)) => matches!((a.parse::<usize>(), b.parse::<usize>()), (Ok(a), Ok(b)) if (a..=b).contains(&cpu)),
        None => part.trim().parse::<usize>() == Ok(cpu),
    })
}

/// Device interrupts delivered to the loop's CPU: each is a stall of the
/// loop at an instant it does not choose (a disk write of any process on
/// the box completes there).
fn check_irq_affinity(p: &Probe, cpu: usize) -> RtCheckItem {
    let Some(table) = p.read("/proc/interrupts") else {
        return item(
            "device IRQs on the loop CPU",
            UNAVAILABLE.into(),
            false,
            "mount /proc",
        );
    };
    let mut lines = table.lines();
    let col = lines
        .next()
        .and_then(|h| h.split_whitespace().position(|c| c == format!("CPU{cpu}")));
    let mut hits: Vec<String> = Vec::new();
    for l in lines {
        let mut f = l.split_whitespace();
        let Some(irq) = f.next().and_then(|n| n.strip_suffix(':')) else {
            continue;
        };
        if irq.parse::<u32>().is_err() {
            continue; // NMI, LOC, ...: per-CPU, not movable
        }
        let counts: Vec<&str> = f.collect();
        let on_cpu = col
            .and_then(|c| counts.get(c))
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or(0);
        let name = counts.last().copied().unwrap_or("?");
        let eff = p
            .read(&format!("/proc/irq/{irq}/effective_affinity_list"))
            .or_else(|| p.read(&format!("/proc/irq/{irq}/smp_affinity_list")));
        if on_cpu > 0 && eff.as_deref().is_some_and(|e| list_has(e, cpu)) {
            hits.push(format!("{irq} {name}"));
        }
    }
    let ok = hits.is_empty();
    let value = if ok {
        format!("none on CPU {cpu}")
    } else {
        format!("CPU {cpu} serves {}", hits.join(", "))
    };
    let first = hits
        .first()
        .and_then(|h| h.split_whitespace().next())
        .unwrap_or("N");
    item(
        "device IRQs on the loop CPU",
        value,
        ok,
        format!(
            "move them off CPU {cpu}: echo 0 > /proc/irq/{first}/smp_affinity_list (each listed \
             IRQ; irqbalance may undo it: stop it or give it IRQBALANCE_BANNED_CPULIST={cpu}), or \
             boot with irqaffinity=0"
        ),
    )
}

fn check_smt(p: &Probe) -> RtCheckItem {
    let (value, ok) = match p.read("/sys/devices/system/cpu/smt/active").as_deref() {
        Some("0") => ("off".to_string(), true),
        Some("1") => ("on".to_string(), false),
        Some(other) => (other.to_string(), false),
        // No SMT control: the kernel or CPU has no SMT to switch.
        None => (format!("{UNAVAILABLE} (no SMT control)"), true),
    };
    item(
        "SMT (hyper-threading)",
        value,
        ok,
        "echo off > /sys/devices/system/cpu/smt/control (or boot with nosmt), or keep the \
         master CPU's sibling idle",
    )
}

fn check_cpus(p: &Probe) -> RtCheckItem {
    let list = p.read("/sys/devices/system/cpu/online");
    let (value, ok) = match (p.online_cpus, list) {
        (Some(n), Some(l)) => (format!("{n} online ({l})"), n >= 2),
        (Some(n), None) => (format!("{n} online"), n >= 2),
        (None, _) => (UNAVAILABLE.to_string(), false),
    };
    item(
        "CPUs",
        value,
        ok,
        "give the machine at least 2 CPUs: one for the master loop, one for everything else",
    )
}

fn check_clocksource(p: &Probe) -> RtCheckItem {
    let base = "/sys/devices/system/clocksource/clocksource0";
    let current = p.read(&format!("{base}/current_clocksource"));
    let available = p
        .read(&format!("{base}/available_clocksource"))
        .unwrap_or_else(|| UNAVAILABLE.to_string());
    let (value, ok) = match current {
        Some(c) => {
            let ok = FAST_CLOCKSOURCES.contains(&c.as_str());
            (c, ok)
        }
        None => (UNAVAILABLE.to_string(), false),
    };
    item(
        "clocksource",
        value,
        ok,
        format!(
            "echo tsc > {base}/current_clocksource (available: {available}), or boot with \
             clocksource=tsc tsc=reliable"
        ),
    )
}

impl RtCheckReport {
    /// The items that fail.
    pub fn shortfalls(&self) -> impl Iterator<Item = &RtCheckItem> {
        self.items.iter().filter(|i| !i.ok)
    }

    /// A readable table, then one fix per shortfall.
    pub fn render(&self) -> String {
        use std::fmt::Write as _;
        let name_w = self
            .items
            .iter()
            .map(|i| i.name.chars().count())
            .max()
            .unwrap_or(4)
            .max(5);
        let mut out = String::new();
        let _ = writeln!(
            out,
            "real-time environment check (for SCHED_FIFO priority {})",
            self.required_priority
        );
        let _ = writeln!(out, "{:<name_w$}  {:<4}  value", "check", "ok");
        let value_w = self
            .items
            .iter()
            .map(|i| i.value.chars().count())
            .max()
            .unwrap_or(5);
        let _ = writeln!(
            out,
            "{}",
            "-".repeat(name_w + 2 + 4 + 2 + value_w.clamp(5, 80))
        );
        for i in &self.items {
            let ok = if i.ok { "ok" } else { "FAIL" };
            let _ = writeln!(out, "{:<name_w$}  {ok:<4}  {}", i.name, i.value);
        }
        let fails: Vec<_> = self.shortfalls().collect();
        if fails.is_empty() {
            let _ = writeln!(out, "\nall {} checks ok", self.items.len());
        } else {
            let _ = writeln!(out, "\nfixes:");
            for i in &fails {
                if let Some(fix) = &i.fix {
                    let _ = writeln!(out, "  {}: {fix}", i.name);
                }
            }
            let _ = writeln!(
                out,
                "\n{} of {} checks ok",
                self.items.len() - fails.len(),
                self.items.len()
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn write_file(root: &Path, abs: &str, content: &str) {
        let path = root.join(abs.trim_start_matches('/'));
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).unwrap();
        }
        std::fs::write(path, content).unwrap();
    }

    fn fresh_root() -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix("rt-check-")
            .tempdir()
            .unwrap()
    }

    fn probe(root: &Path) -> Probe {
        Probe {
            root: root.to_path_buf(),
            uname_release: Some("6.1.0-test".into()),
            uname_version: Some("#1 SMP PREEMPT_DYNAMIC".into()),
            euid: 1000,
            rtprio: Some((Some(0), Some(0))),
            memlock_bytes: Some((Some(8 << 20), Some(8 << 20))),
            online_cpus: Some(4),
        }
    }

    fn get<'a>(r: &'a RtCheckReport, name: &str) -> &'a RtCheckItem {
        r.items.iter().find(|i| i.name == name).unwrap()
    }

    #[test]
    fn empty_root_is_robust_and_says_unavailable() {
        let root_dir = fresh_root();
        let root = root_dir.path().to_path_buf();
        let mut p = probe(&root);
        p.uname_version = None;
        p.rtprio = None;
        p.memlock_bytes = None;
        p.online_cpus = None;
        let r = evaluate(&p, 80);
        assert!(!r.all_ok);
        for name in [
            "PREEMPT_RT kernel",
            "RLIMIT_RTPRIO",
            "RLIMIT_MEMLOCK",
            "CPUs",
            "clocksource",
        ] {
            let i = get(&r, name);
            assert_eq!(i.value, UNAVAILABLE, "{name}");
            assert!(!i.ok && i.fix.is_some(), "{name}");
        }
        assert!(
            get(&r, "CPU frequency governor")
                .value
                .starts_with(UNAVAILABLE)
        );
        assert!(get(&r, "CPU frequency governor").ok);
        assert!(get(&r, "SMT (hyper-threading)").ok);
        assert!(get(&r, "RT throttling (sched_rt_runtime_us)").value == UNAVAILABLE);
        let text = r.render();
        assert!(text.contains("fixes:"));
    }

    #[test]
    fn preempt_rt_detected_three_ways() {
        let root_dir = fresh_root();
        let root = root_dir.path().to_path_buf();
        let mut p = probe(&root);
        assert!(!get(&evaluate(&p, 80), "PREEMPT_RT kernel").ok);
        p.uname_version = Some("#1 SMP PREEMPT_RT Debian 6.1.0".into());
        assert!(get(&evaluate(&p, 80), "PREEMPT_RT kernel").ok);
        p.uname_version = Some("#1 SMP PREEMPT RT".into());
        assert!(get(&evaluate(&p, 80), "PREEMPT_RT kernel").ok);
        p.uname_version = Some("#1 SMP".into());
        write_file(
            &root,
            "/boot/config-6.1.0-test",
            "CONFIG_SMP=y\nCONFIG_PREEMPT_RT=y\n",
        );
        let i = evaluate(&p, 80).items.remove(0);
        assert!(i.ok && i.value.contains("kernel config"), "{i:?}");
        let root2_dir = fresh_root();
        let root2 = root2_dir.path().to_path_buf();
        let mut p2 = probe(&root2);
        p2.uname_version = Some("#1 SMP".into());
        write_file(&root2, "/sys/kernel/realtime", "1\n");
        assert!(get(&evaluate(&p2, 80), "PREEMPT_RT kernel").ok);
        let fix = get(
            &evaluate(&probe(fresh_root().path()), 80),
            "PREEMPT_RT kernel",
        )
        .fix
        .clone();
        assert!(fix.unwrap().contains("linux-image-rt-amd64"));
    }

    #[test]
    fn limits_and_capabilities() {
        let root_dir = fresh_root();
        let root = root_dir.path().to_path_buf();
        let mut p = probe(&root);
        write_file(
            &root,
            "/proc/self/status",
            "Name:\tx\nCapEff:\t0000000000000000\n",
        );
        let r = evaluate(&p, 80);
        let rtprio = get(&r, "RLIMIT_RTPRIO");
        assert!(!rtprio.ok);
        assert_eq!(rtprio.value, "soft 0, hard 0");
        assert!(rtprio.fix.as_ref().unwrap().contains("rtprio 99"));
        assert!(!get(&r, "RLIMIT_MEMLOCK").ok);
        assert!(!get(&r, "privileges").ok);
        // Enough rtprio for 80 but not 90.
        p.rtprio = Some((Some(85), Some(99)));
        assert!(get(&evaluate(&p, 80), "RLIMIT_RTPRIO").ok);
        assert!(!get(&evaluate(&p, 90), "RLIMIT_RTPRIO").ok);
        // Root-like capabilities bypass both limits.
        let caps = (1u64 << CAP_SYS_NICE) | (1u64 << CAP_IPC_LOCK);
        write_file(
            &root,
            "/proc/self/status",
            &format!("CapEff:\t{caps:016x}\n"),
        );
        p.euid = 0;
        let r = evaluate(&p, 90);
        assert!(get(&r, "RLIMIT_RTPRIO").ok);
        assert!(get(&r, "RLIMIT_MEMLOCK").ok);
        assert!(get(&r, "privileges").ok);
        assert!(get(&r, "privileges").value.starts_with("euid 0 (root)"));
    }

    #[test]
    fn sysfs_and_procfs_values() {
        let root_dir = fresh_root();
        let root = root_dir.path().to_path_buf();
        let p = probe(&root);
        write_file(&root, "/proc/sys/kernel/sched_rt_runtime_us", "950000\n");
        write_file(&root, "/proc/sys/kernel/sched_rt_period_us", "1000000\n");
        write_file(
            &root,
            "/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor",
            "performance\n",
        );
        write_file(
            &root,
            "/sys/devices/system/cpu/cpu1/cpufreq/scaling_governor",
            "powersave\n",
        );
        write_file(&root, "/sys/devices/system/cpu/isolated", "\n");
        write_file(&root, "/sys/devices/system/cpu/nohz_full", "(null)\n");
        write_file(&root, "/sys/devices/system/cpu/smt/active", "1\n");
        write_file(&root, "/sys/devices/system/cpu/online", "0-3\n");
        write_file(
            &root,
            "/sys/devices/system/clocksource/clocksource0/current_clocksource",
            "hpet\n",
        );
        write_file(
            &root,
            "/sys/devices/system/clocksource/clocksource0/available_clocksource",
            "tsc hpet acpi_pm\n",
        );
        let r = evaluate(&p, 80);
        let thr = get(&r, "RT throttling (sched_rt_runtime_us)");
        assert!(!thr.ok);
        assert!(thr.value.contains("95.0%"), "{}", thr.value);
        assert!(
            thr.fix
                .as_ref()
                .unwrap()
                .starts_with("echo -1 > /proc/sys/kernel/sched_rt_runtime_us")
        );
        let gov = get(&r, "CPU frequency governor");
        assert_eq!(gov.value, "cpu0=performance cpu1=powersave");
        assert!(
            !gov.ok
                && gov
                    .fix
                    .as_ref()
                    .unwrap()
                    .contains("cpupower frequency-set -g performance")
        );
        let iso = get(&r, "isolated CPUs");
        assert_eq!(iso.value, "none");
        assert!(
            iso.fix
                .as_ref()
                .unwrap()
                .contains("isolcpus=3 nohz_full=3 rcu_nocbs=3")
        );
        assert_eq!(get(&r, "nohz_full CPUs").value, "none");
        assert!(!get(&r, "SMT (hyper-threading)").ok);
        assert_eq!(get(&r, "CPUs").value, "4 online (0-3)");
        let cs = get(&r, "clocksource");
        assert!(
            !cs.ok
                && cs
                    .fix
                    .as_ref()
                    .unwrap()
                    .contains("available: tsc hpet acpi_pm")
        );

        write_file(&root, "/proc/sys/kernel/sched_rt_runtime_us", "-1\n");
        write_file(
            &root,
            "/sys/devices/system/cpu/cpu1/cpufreq/scaling_governor",
            "performance\n",
        );
        write_file(&root, "/sys/devices/system/cpu/isolated", "3\n");
        write_file(&root, "/sys/devices/system/cpu/nohz_full", "3\n");
        write_file(&root, "/sys/devices/system/cpu/smt/active", "0\n");
        write_file(
            &root,
            "/sys/devices/system/clocksource/clocksource0/current_clocksource",
            "tsc\n",
        );
        let r = evaluate(&p, 80);
        for name in [
            "RT throttling (sched_rt_runtime_us)",
            "CPU frequency governor",
            "isolated CPUs",
            "nohz_full CPUs",
            "SMT (hyper-threading)",
            "clocksource",
        ] {
            let i = get(&r, name);
            assert!(i.ok && i.fix.is_none(), "{i:?}");
        }
        assert_eq!(get(&r, "isolated CPUs").value, "3");
    }

    #[test]
    fn device_irqs_on_the_loop_cpu() {
        let root_dir = fresh_root();
        let root = root_dir.path().to_path_buf();
        write_file(
            &root,
            "/proc/interrupts",
            "           CPU0       CPU1\n 36:          0     117778  PCI-MSIX  1-edge  virtio1-req.0\n 41:       1857          0  PCI-MSIX  1-edge  virtio3-rx\n 42:          0       4773  PCI-MSIX  2-edge  virtio3-tx\nLOC:    5639977    1279997   Local timer interrupts\n",
        );
        write_file(&root, "/proc/irq/36/effective_affinity_list", "1\n");
        write_file(&root, "/proc/irq/41/effective_affinity_list", "0\n");
        // Moved away since it fired on CPU 1: not a finding.
        write_file(&root, "/proc/irq/42/effective_affinity_list", "0\n");
        // Two CPUs: the loop's is the last, CPU 1.
        let mut pr = probe(&root);
        pr.online_cpus = Some(2);
        let r = evaluate(&pr, 80);
        let i = get(&r, "device IRQs on the loop CPU");
        assert!(!i.ok);
        assert_eq!(i.value, "CPU 1 serves 36 virtio1-req.0");
        assert!(
            i.fix
                .as_deref()
                .unwrap()
                .contains("/proc/irq/36/smp_affinity_list")
        );
        write_file(&root, "/proc/irq/36/effective_affinity_list", "0\n");
        let r = evaluate(&pr, 80);
        assert!(get(&r, "device IRQs on the loop CPU").ok);
        assert!(list_has("0-1,3", 1) && list_has("0-1,3", 3) && !list_has("0-1,3", 2));
    }

    #[test]
    fn runs_and_renders_on_this_machine() {
        let r = rt_check();
        assert_eq!(r.items.len(), 12);
        assert_eq!(r.all_ok, r.items.iter().all(|i| i.ok));
        for i in &r.items {
            assert!(!i.value.is_empty(), "{}", i.name);
            assert_eq!(i.ok, i.fix.is_none(), "{}", i.name);
        }
        let text = r.render();
        for i in &r.items {
            assert!(text.contains(&i.name));
        }
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(json["items"].as_array().unwrap().len(), 12);
    }
}
