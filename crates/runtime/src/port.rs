//! The loops' ports as traits: a receiving and a publishing end of one hop.
//! The processes use iceoryx2 ([`crate::iox`]); unit tests and benchmarks of
//! the loop body use in-memory queues ([`crate::mem`]). Neither end may
//! block, allocate on our side, or panic.

/// The transport failed to hand over a sample (counted by the caller; the
/// loop goes on).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("receive failed")]
pub struct RecvError;

/// A subscriber.
pub trait Inbox<T> {
    /// The next queued sample, `Ok(None)` when there is none.
    fn receive(&mut self) -> Result<Option<T>, RecvError>;
    /// Attaches to publishers that appeared since (before the first cycle,
    /// so the loop does not map their shared memory).
    fn connect(&mut self) {}
}

/// A publisher.
pub trait Outbox<T> {
    /// Sends `v`; false when the transport refused it (counted by the caller).
    fn publish(&mut self, v: T) -> bool;
    fn connect(&mut self) {}
}
