//! `telepass soak`: the three processes at full rate through the lossy,
//! jittered link for a long time, under the ordinary supervisor (with
//! restarts off: a death is a broken invariant). While it runs, a monitor
//! thread reads the processes' live snapshots every interval, writes a
//! partial `soak.json` (`"complete": false`, [`partial`]) and reports
//! progress. At the end every sample is accounted for at every hop by
//! sequence number ([`crate::accounting`]) and the final `soak.json` is
//! written ([`verdict`]).
//!
//! Both summaries are typed; they are written through `serde_json::Value`
//! so `soak.json` keeps the sorted keys it has always had.

mod partial;
mod verdict;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use config::Experiment;
use protocol::{Direction, Role};
use ptdpc::PcMode;
use results::ResultsError;
use results::files::{read_json, snapshot_path, write_json_atomic};
use results::snapshot::Snapshot;
use serde::Serialize;
use serde::ser::SerializeMap;
use teleop::Scenario;

use crate::{SuperviseError, SupervisorOpts};

pub use partial::{PartialHop, PartialSummary, partial_summary, progress_line};
pub use verdict::{
    HopVerdict, LinkSide, RecordingRef, SoakFiles, SoakSummary, WithMax, WithTotal, final_summary,
};

/// Samples sent in the last `max delay + this` of the run are in flight at
/// the stop: the receivers' poll periods, the slave's step and the stop
/// itself, with room to spare.
pub const IN_FLIGHT_MARGIN_S: f64 = 1.0;
/// Default allowed growth of each process's resident set over the steady
/// state: far below what a leak of one small block per 1 kHz cycle makes in
/// a minute (≈ 4 MiB), far above the writer thread's buffers settling.
pub const RSS_TOLERANCE_KIB: u64 = 4096;

const ROLES: [Role; 3] = [Role::Master, Role::Slave, Role::Shim];

/// How to run a soak.
#[derive(Debug, Clone)]
pub struct SoakOpts {
    /// The `telepass` binary for the children.
    pub exe: PathBuf,
    /// The experiment file, given to every child.
    pub config: PathBuf,
    pub namespace: String,
    pub duration_s: f64,
    /// Progress and partial `soak.json` every this many seconds.
    pub interval_s: f64,
    pub out: PathBuf,
    pub pc: PcMode,
    pub rss_tolerance_kib: u64,
    /// Record the soak into this MCAP file.
    pub record: Option<PathBuf>,
    /// Hardware in the loop (`telepass soak --hil`): see `SupervisorOpts::hil`.
    pub hil: bool,
}

/// A value per loop process, keyed by role name in `soak.json`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PerRole<T> {
    pub master: T,
    pub slave: T,
    pub shim: T,
}

impl<T> PerRole<T> {
    pub fn from_fn(mut f: impl FnMut(Role) -> T) -> Self {
        Self {
            master: f(Role::Master),
            slave: f(Role::Slave),
            shim: f(Role::Shim),
        }
    }

    /// `None` for a role that is not a loop process.
    pub fn get(&self, role: Role) -> Option<&T> {
        match role {
            Role::Master => Some(&self.master),
            Role::Slave => Some(&self.slave),
            Role::Shim => Some(&self.shim),
            Role::Supervisor | Role::Bridge | Role::Wheel | Role::Vehicle => None,
        }
    }

    /// In the order of the file's tables: master, slave, shim.
    pub fn iter(&self) -> [(Role, &T); 3] {
        [
            (Role::Master, &self.master),
            (Role::Slave, &self.slave),
            (Role::Shim, &self.shim),
        ]
    }
}

impl<T: Serialize> Serialize for PerRole<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(3))?;
        for (r, v) in self.iter() {
            m.serialize_entry(&r, v)?;
        }
        m.end()
    }
}

/// A value per link direction, keyed by direction name in `soak.json`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PerDirection<T> {
    pub forward: T,
    pub backward: T,
}

impl<T: Serialize> Serialize for PerDirection<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(2))?;
        m.serialize_entry(&Direction::Forward, &self.forward)?;
        m.serialize_entry(&Direction::Backward, &self.backward)?;
        m.end()
    }
}

/// `summary` as pretty JSON with sorted keys, atomically.
fn write_summary(path: &Path, summary: &impl Serialize) -> Result<(), ResultsError> {
    let v = serde_json::to_value(summary).map_err(|source| ResultsError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    write_json_atomic(path, &v)
}

/// Runs the soak; the children write their live snapshots and interval
/// histograms every `interval_s`. `progress` is called from the monitor
/// thread with each partial summary. The final summary holds the verdict
/// (`invariants_held`) and whether the run was cut short (`interrupted`).
pub fn run(
    exp: &Experiment,
    opts: &SoakOpts,
    progress: &(dyn Fn(&PartialSummary) + Sync),
) -> Result<SoakSummary, SuperviseError> {
    teleop::with_scenario!(exp.scenario, S => run_as::<S>(exp, opts, progress))
}

fn run_as<S: Scenario>(
    exp: &Experiment,
    opts: &SoakOpts,
    progress: &(dyn Fn(&PartialSummary) + Sync),
) -> Result<SoakSummary, SuperviseError> {
    let dir = opts.out.join("processes");
    std::fs::create_dir_all(&dir).map_err(|e| SuperviseError::io(&dir, e))?;
    let soak_json = opts.out.join("soak.json");
    // A previous soak's files must not pass for this one's.
    let _ = std::fs::remove_file(&soak_json);
    for role in ROLES {
        let _ = std::fs::remove_file(snapshot_path(&dir, role));
    }
    for stale in crate::recordings::process_recordings(std::slice::from_ref(&dir)) {
        let _ = std::fs::remove_file(stale);
    }
    let exp = exp
        .with_overrides(&[
            ("runtime.restart".into(), "never".into()),
            (
                "experiment.duration_s".into(),
                format!("{}", opts.duration_s),
            ),
        ])
        .map_err(|e| SuperviseError::Config(e.to_string()))?;
    let sup = SupervisorOpts {
        exe: opts.exe.clone(),
        config: Some(opts.config.clone()),
        namespace: opts.namespace.clone(),
        duration_s: opts.duration_s,
        live_interval_s: Some(opts.interval_s),
        record: opts.record.is_some(),
        hil: opts.hil,
    };
    let began = Instant::now();
    let done = AtomicBool::new(false);
    let runs = std::thread::scope(|s| {
        let monitor = s.spawn(|| monitor(opts, &dir, &soak_json, began, &done, progress));
        let r = crate::supervisor::run::<S>(&exp, &sup, &[opts.pc], &|_| dir.clone());
        done.store(true, Ordering::Release);
        monitor.thread().unpark();
        let _ = monitor.join();
        r
    })?;
    let Some(run) = runs.into_iter().next() else {
        return Err(SuperviseError::Interrupted);
    };
    let mut summary = final_summary(&exp, opts, &run, &dir, began.elapsed().as_secs_f64())?;
    if let Some(out) = &opts.record {
        let rep = crate::recordings::merge_run_recordings(std::slice::from_ref(&dir), out)?;
        summary.recording = Some(RecordingRef {
            path: out.clone(),
            messages: rep.messages,
            damaged_inputs: rep.inputs.iter().filter(|i| i.damage.is_some()).count(),
        });
    }
    write_summary(&soak_json, &summary)?;
    Ok(summary)
}

fn monitor(
    opts: &SoakOpts,
    dir: &Path,
    soak_json: &Path,
    began: Instant,
    done: &AtomicBool,
    progress: &(dyn Fn(&PartialSummary) + Sync),
) {
    let interval = Duration::from_secs_f64(opts.interval_s.max(0.1));
    let mut k = 1u32;
    loop {
        let next = interval * k;
        loop {
            if done.load(Ordering::Acquire) {
                return;
            }
            let el = began.elapsed();
            if el >= next {
                break;
            }
            std::thread::park_timeout(next - el);
        }
        k += 1;
        let snaps: BTreeMap<Role, Snapshot> = ROLES
            .iter()
            .filter_map(|r| Some((*r, read_json(&snapshot_path(dir, *r)).ok()?)))
            .collect();
        let partial = partial_summary(opts, &snaps, began.elapsed().as_secs_f64());
        if let Err(e) = write_summary(soak_json, &partial) {
            eprintln!("soak: warning: {e}");
        }
        progress(&partial);
    }
}
