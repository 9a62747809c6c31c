//! In-memory ports for unit tests and benchmarks of the loop body: a
//! bounded queue shared by one publishing and one receiving end on the same
//! thread. Like an iceoryx2 service with safe overflow, a full queue drops
//! its oldest sample. Storage is allocated up front.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

use crate::port::{Inbox, Outbox, RecvError};

#[derive(Debug)]
struct Queue<T> {
    items: VecDeque<T>,
    cap: usize,
    overflowed: u64,
    fail_next: bool,
}

/// The publishing end.
#[derive(Debug, Clone)]
pub struct MemOutbox<T>(Rc<RefCell<Queue<T>>>);

/// The receiving end.
#[derive(Debug, Clone)]
pub struct MemInbox<T>(Rc<RefCell<Queue<T>>>);

/// A queue of `cap` samples.
pub fn channel<T>(cap: usize) -> (MemOutbox<T>, MemInbox<T>) {
    let q = Rc::new(RefCell::new(Queue {
        items: VecDeque::with_capacity(cap.max(1)),
        cap: cap.max(1),
        overflowed: 0,
        fail_next: false,
    }));
    (MemOutbox(q.clone()), MemInbox(q))
}

impl<T> Outbox<T> for MemOutbox<T> {
    fn publish(&mut self, v: T) -> bool {
        let mut q = self.0.borrow_mut();
        if std::mem::take(&mut q.fail_next) {
            return false;
        }
        if q.items.len() == q.cap {
            q.items.pop_front();
            q.overflowed += 1;
        }
        q.items.push_back(v);
        true
    }
}

impl<T> Inbox<T> for MemInbox<T> {
    fn receive(&mut self) -> Result<Option<T>, RecvError> {
        Ok(self.0.borrow_mut().items.pop_front())
    }
}

impl<T> MemOutbox<T> {
    /// The next publish fails (as a refused loan would).
    pub fn fail_next(&self) {
        self.0.borrow_mut().fail_next = true;
    }
}

impl<T: Clone> MemInbox<T> {
    /// Everything queued now, oldest first, without taking it.
    pub fn peek_all(&self) -> Vec<T> {
        self.0.borrow().items.iter().cloned().collect()
    }

    /// Takes everything queued now.
    pub fn take_all(&self) -> Vec<T> {
        self.0.borrow_mut().items.drain(..).collect()
    }

    pub fn overflowed(&self) -> u64 {
        self.0.borrow().overflowed
    }
}

/// An in-memory receiving end whose samples come from a function of the
/// time it is polled: a scripted peer for tests and benchmarks (e.g. a
/// spring echoing the master's position as feedback).
#[derive(Debug)]
pub struct FnInbox<F>(pub F);

impl<T, F: FnMut() -> Option<T>> Inbox<T> for FnInbox<F> {
    #[inline]
    fn receive(&mut self) -> Result<Option<T>, RecvError> {
        Ok((self.0)())
    }
}

/// An outbox that only counts.
#[derive(Debug, Default, Clone, Copy)]
pub struct NullOutbox {
    pub sent: u64,
}

impl<T> Outbox<T> for NullOutbox {
    #[inline]
    fn publish(&mut self, _v: T) -> bool {
        self.sent += 1;
        true
    }
}
