//! Holding `/dev/cpu_dma_latency`: while a process keeps the file open with
//! a value written to it, the kernel keeps every CPU out of idle states whose
//! exit latency exceeds that value. cyclictest holds it at 0 µs for its whole
//! run, so a loop measured beside cyclictest must do the same or the
//! comparison measures the idle-state policy, not the loop.

use std::fs::File;
use std::io::{Read, Write};

const PATH: &str = "/dev/cpu_dma_latency";

/// An open request; the kernel drops it when this is dropped (or the process exits).
#[derive(Debug)]
pub struct CpuDmaLatency {
    _file: File,
    requested_us: u32,
}

impl CpuDmaLatency {
    /// Requests at most `us` µs of CPU wake-up latency. Needs root (the
    /// device is mode 0600); the error says why it was not applied.
    pub fn hold(us: u32) -> Result<Self, String> {
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(PATH)
            .map_err(|e| match e.kind() {
                std::io::ErrorKind::PermissionDenied => {
                    format!("{PATH}: {e}; only root may hold it (the device is mode 0600)")
                }
                _ => format!("{PATH}: {e}"),
            })?;
        let v = i32::try_from(us).map_err(|_| format!("{PATH}: {us} µs is out of range"))?;
        file.write_all(&v.to_ne_bytes())
            .map_err(|e| format!("{PATH}: write: {e}"))?;
        Ok(Self {
            _file: file,
            requested_us: us,
        })
    }

    pub fn requested_us(&self) -> u32 {
        self.requested_us
    }
}

/// The latency limit in force now (the smallest of all holders), µs.
pub fn current_us() -> Option<u32> {
    let mut b = [0u8; 4];
    File::open(PATH).ok()?.read_exact(&mut b).ok()?;
    u32::try_from(i32::from_ne_bytes(b)).ok()
}
