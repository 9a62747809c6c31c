//! One part's window during a replay: the rows the stream has passed that
//! cannot run yet, and the received samples not yet handed to a step.
//!
//! A row runs once its lane has shown a sample received after the row's
//! wake (the lane's samples are in receive order), or once the stream has
//! ended: until then a sample still to come could be its input. A process
//! writes a step's inputs no later than the chunk after its row, so the
//! window is a few chunks' rows of one side plus, while its link is silent,
//! the rows since the last sample — never the file.

use std::collections::VecDeque;

use serde_json::Value;

use crate::ReplayError;
use crate::parts::Received;
use crate::rerun::{Divergence, Step};

struct Pending {
    /// `step` and `wake_ns`; None if the row lacks either.
    stamps: Option<(u64, u64)>,
    row: Value,
}

/// The window of one part, and how its re-run stands.
#[derive(Default)]
pub struct Lane {
    received: VecDeque<Received>,
    pending: VecDeque<Pending>,
    /// The newest accepted sample since the previous row ran.
    newest: Option<Value>,
    /// The device, once the config and the part are known.
    runner: Option<(Box<dyn Step>, String)>,
    /// Rows run and matched.
    matched: usize,
    /// Why the re-run stopped: the first divergence, or an error.
    stop: Option<Result<Divergence, ReplayError>>,
}

impl std::fmt::Debug for Lane {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lane")
            .field("held", &self.held())
            .field("matched", &self.matched)
            .finish_non_exhaustive()
    }
}

impl Lane {
    /// Rows and samples held now.
    pub fn held(&self) -> usize {
        self.received.len() + self.pending.len()
    }

    /// The re-run has stopped: what else arrives is dropped.
    fn stopped(&self) -> bool {
        self.stop.is_some()
    }

    /// Starts the re-run (`label` names the part in errors); once.
    pub fn start(&mut self, runner: Result<Box<dyn Step>, ReplayError>, label: String) {
        if self.runner.is_some() {
            return;
        }
        match runner {
            Ok(r) if !self.stopped() => {
                self.runner = Some((r, label));
                self.run(false);
            }
            Ok(_) => {}
            Err(e) => self.halt(Err(e)),
        }
    }

    /// Ends the re-run early; nothing more is held.
    pub fn halt(&mut self, why: Result<Divergence, ReplayError>) {
        if self.stop.is_none() {
            self.stop = Some(why);
        }
        self.runner = None;
        self.received = VecDeque::new();
        self.pending = VecDeque::new();
        self.newest = None;
    }

    pub fn sample(&mut self, r: Received) {
        if !self.stopped() {
            self.received.push_back(r);
            self.run(false);
        }
    }

    pub fn row(&mut self, row: Value) {
        if !self.stopped() {
            let stamps = row["step"].as_u64().zip(row["wake_ns"].as_u64());
            self.pending.push_back(Pending { stamps, row });
            self.run(false);
        }
    }

    /// The stream ended: every row left runs with the samples there are.
    pub fn close(&mut self) {
        self.run(true);
    }

    /// Runs every row whose input is known.
    fn run(&mut self, closed: bool) {
        let Some((runner, label)) = self.runner.as_mut() else {
            return;
        };
        let why = loop {
            let Some(front) = self.pending.front() else {
                return;
            };
            let Some((step, wake)) = front.stamps else {
                break Err(ReplayError::Device(format!(
                    "{label}: row {} has no step or wake_ns",
                    self.matched
                )));
            };
            while let Some(r) = self.received.pop_front() {
                if r.rx_ns > wake {
                    self.received.push_front(r);
                    break;
                }
                if r.accepted {
                    self.newest = Some(r.sample);
                }
            }
            if self.received.is_empty() && !closed {
                return;
            }
            let Some(p) = self.pending.pop_front() else {
                return;
            };
            match runner.step(self.matched, step, &p.row, self.newest.take().as_ref()) {
                Ok(None) => self.matched += 1,
                Ok(Some(d)) => break Ok(d),
                Err(e) => break Err(e),
            }
        };
        self.halt(why);
    }

    /// Rows matched, and the first divergence; or why the part could not
    /// be re-run.
    pub fn outcome(self) -> Result<(usize, Option<Divergence>), ReplayError> {
        match self.stop {
            None => Ok((self.matched, None)),
            Some(Ok(d)) => Ok((self.matched, Some(d))),
            Some(Err(e)) => Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// Records each row's input, and diverges at row `diverge_at`.
    struct Echo {
        inputs: std::rc::Rc<std::cell::RefCell<Vec<Option<u64>>>>,
        diverge_at: usize,
    }

    impl Step for Echo {
        fn step(
            &mut self,
            k: usize,
            step: u64,
            _: &Value,
            input: Option<&Value>,
        ) -> Result<Option<Divergence>, ReplayError> {
            self.inputs
                .borrow_mut()
                .push(input.and_then(|v| v["seq"].as_u64()));
            Ok((k == self.diverge_at).then(|| Divergence {
                row: k,
                step,
                t_s: 0.0,
                fields: vec![],
            }))
        }
    }

    fn rx(rx_ns: u64, accepted: bool, seq: u64) -> Received {
        Received {
            rx_ns,
            accepted,
            sample: json!({ "seq": seq }),
        }
    }

    fn row(step: u64, wake_ns: u64) -> Value {
        json!({ "step": step, "wake_ns": wake_ns })
    }

    fn lane(diverge_at: usize) -> (Lane, std::rc::Rc<std::cell::RefCell<Vec<Option<u64>>>>) {
        let inputs = std::rc::Rc::default();
        let mut l = Lane::default();
        let echo = Echo {
            inputs: std::rc::Rc::clone(&inputs),
            diverge_at,
        };
        l.start(Ok(Box::new(echo)), "t".into());
        (l, inputs)
    }

    #[test]
    fn a_row_waits_for_a_sample_after_its_wake_and_takes_the_newest_accepted() {
        let (mut l, inputs) = lane(usize::MAX);
        // A row comes before the samples it used (rows are drained first).
        l.row(row(1, 100));
        l.sample(rx(50, true, 1));
        l.sample(rx(90, true, 2));
        l.sample(rx(95, false, 3));
        assert!(inputs.borrow().is_empty(), "no sample after its wake yet");
        assert_eq!(l.held(), 1);
        l.sample(rx(150, true, 4));
        assert_eq!(*inputs.borrow(), [Some(2)]);
        // Nothing since the previous row: no input; the last row runs at
        // the end of the stream.
        l.row(row(2, 120));
        l.row(row(3, 200));
        assert_eq!(*inputs.borrow(), [Some(2), None]);
        l.close();
        assert_eq!(*inputs.borrow(), [Some(2), None, Some(4)]);
        assert_eq!(l.held(), 0);
        assert_eq!(l.outcome().unwrap(), (3, None));
    }

    #[test]
    fn rows_before_the_device_are_held_and_a_divergence_drops_the_rest() {
        let mut l = Lane::default();
        l.row(row(1, 100));
        l.sample(rx(150, true, 1));
        assert_eq!(l.held(), 2);
        let inputs = std::rc::Rc::default();
        let echo = Echo {
            inputs: std::rc::Rc::clone(&inputs),
            diverge_at: 1,
        };
        l.start(Ok(Box::new(echo)), "t".into());
        assert_eq!(*inputs.borrow(), [None]);
        l.row(row(2, 200));
        l.row(row(3, 300));
        l.sample(rx(400, true, 2));
        assert_eq!(*inputs.borrow(), [None, Some(1)]);
        assert_eq!(l.held(), 0, "stopped at the divergence");
        let (rows, d) = l.outcome().unwrap();
        assert_eq!((rows, d.map(|d| d.row)), (1, Some(1)));
    }

    #[test]
    fn a_row_without_stamps_stops_the_part_when_its_turn_comes() {
        let (mut l, _) = lane(usize::MAX);
        l.row(json!({ "step": 1 }));
        l.close();
        let e = l.outcome().unwrap_err().to_string();
        assert!(e.contains("row 0 has no step or wake_ns"), "{e}");
    }
}
