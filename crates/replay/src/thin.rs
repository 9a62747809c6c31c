//! A part's rows for its figures, held within a bound whatever the run's
//! length. Every row is kept up to [`KEEP_ALL`] (the figures are then
//! exactly those of the whole run); past it, rows fall into buckets of
//! `width` steps and each bucket keeps only its first and last rows and the
//! rows holding some numeric field's minimum or maximum, so a line drawn
//! from one field keeps every peak (the figures draw at most 4,000 points a
//! line, min and max per bucket, anyway). When the buckets pass
//! [`MAX_BUCKETS`] their width doubles and neighbours merge. A line computed
//! from two fields (an error, a difference) may lose a peak narrower than a
//! bucket: at an hour at 1 kHz, about 1 s.

/// Rows kept whole: 200 s at 1 kHz.
pub const KEEP_ALL: usize = 200_000;
/// The first buckets: the span seen so far in this many.
const FIRST_BUCKETS: u64 = 2_000;
/// More than this many buckets: their width doubles.
pub const MAX_BUCKETS: usize = 4_000;

#[derive(Debug)]
struct Kept<R> {
    step: u64,
    /// The row's numeric fields, in the message's key order (NaN where a
    /// field is not a number).
    vals: Box<[f64]>,
    row: R,
}

/// One part's rows, thinned past [`KEEP_ALL`].
#[derive(Debug)]
pub struct Thinned<R> {
    /// All rows (while `width` is 0), else the closed buckets' rows.
    rows: Vec<Kept<R>>,
    /// Steps per bucket; 0 while every row is kept.
    width: u64,
    /// The bucket rows are arriving in, not yet reduced.
    open: Vec<Kept<R>>,
    buckets: usize,
    /// Rows pushed.
    pub seen: u64,
}

impl<R> Default for Thinned<R> {
    fn default() -> Self {
        Self {
            rows: Vec::new(),
            width: 0,
            open: Vec::new(),
            buckets: 0,
            seen: 0,
        }
    }
}

/// The numeric fields of a row's message, in its key order.
pub fn numeric_fields(v: &serde_json::Value) -> Box<[f64]> {
    v.as_object()
        .map(|o| o.values().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())
        .unwrap_or_default()
}

impl<R> Thinned<R> {
    pub fn push(&mut self, step: u64, vals: Box<[f64]>, row: R) {
        self.seen += 1;
        let k = Kept { step, vals, row };
        if self.width == 0 {
            self.rows.push(k);
            if self.rows.len() > KEEP_ALL {
                self.start_thinning();
            }
            return;
        }
        let bucket = |s: u64| s / self.width;
        if self
            .open
            .first()
            .is_some_and(|o| bucket(o.step) != bucket(step))
        {
            self.close_bucket();
        }
        self.open.push(k);
    }

    /// Rows held now (kept and waiting in the open bucket).
    pub fn held(&self) -> usize {
        self.rows.len() + self.open.len()
    }

    /// The kept rows with their steps, in step order.
    pub fn finish(mut self) -> Vec<(u64, R)> {
        if !self.open.is_empty() {
            self.close_bucket();
        }
        let mut rows = self.rows;
        rows.sort_by_key(|k| k.step);
        rows.into_iter().map(|k| (k.step, k.row)).collect()
    }

    fn start_thinning(&mut self) {
        self.rows.sort_by_key(|k| k.step);
        let (first, last) = match (self.rows.first(), self.rows.last()) {
            (Some(f), Some(l)) => (f.step, l.step),
            _ => return,
        };
        self.width = ((last - first + 1).div_ceil(FIRST_BUCKETS)).max(1);
        // The last bucket may still be filling: it stays open.
        let open_from = self
            .rows
            .partition_point(|k| k.step / self.width < last / self.width);
        self.open = self.rows.split_off(open_from);
        self.regroup();
    }

    fn close_bucket(&mut self) {
        let open = std::mem::take(&mut self.open);
        self.rows.extend(reduce(open));
        self.buckets += 1;
        if self.buckets > MAX_BUCKETS {
            self.width *= 2;
            self.regroup();
        }
    }

    /// Reduces the closed rows bucket by bucket at the current width.
    fn regroup(&mut self) {
        let width = self.width;
        let mut out = Vec::with_capacity(self.rows.len());
        let mut group: Vec<Kept<R>> = Vec::new();
        let mut buckets = 0;
        for k in std::mem::take(&mut self.rows) {
            if group
                .first()
                .is_some_and(|g| g.step / width != k.step / width)
            {
                out.extend(reduce(std::mem::take(&mut group)));
                buckets += 1;
            }
            group.push(k);
        }
        if !group.is_empty() {
            out.extend(reduce(group));
            buckets += 1;
        }
        self.rows = out;
        self.buckets = buckets;
    }
}

/// A bucket's first and last rows and, for each numeric field, the rows of
/// its minimum and maximum (finite values only), in their order.
fn reduce<R>(rows: Vec<Kept<R>>) -> Vec<Kept<R>> {
    let n = rows.len();
    if n <= 2 {
        return rows;
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let fields = rows.iter().map(|k| k.vals.len()).max().unwrap_or(0);
    for j in 0..fields {
        let mut lo: Option<(usize, f64)> = None;
        let mut hi: Option<(usize, f64)> = None;
        for (i, k) in rows.iter().enumerate() {
            let Some(&x) = k.vals.get(j).filter(|x| x.is_finite()) else {
                continue;
            };
            if lo.is_none_or(|(_, l)| x < l) {
                lo = Some((i, x));
            }
            if hi.is_none_or(|(_, h)| x > h) {
                hi = Some((i, x));
            }
        }
        for (i, _) in lo.into_iter().chain(hi) {
            keep[i] = true;
        }
    }
    rows.into_iter()
        .zip(keep)
        .filter_map(|(k, kept)| kept.then_some(k))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Field 0 a slow ramp, field 1 zero but for one spike, field 2 a
    /// sawtooth; the row is its step.
    fn vals(step: u64, spike_at: u64) -> Box<[f64]> {
        let spike = if step == spike_at { 7.5 } else { 0.0 };
        let saw = (step % 97) as f64;
        vec![step as f64 * 1e-3, spike, saw].into_boxed_slice()
    }

    #[test]
    fn short_runs_keep_every_row() {
        let mut t = Thinned::default();
        for s in 0..KEEP_ALL as u64 {
            t.push(s, vals(s, 5), s);
        }
        let rows = t.finish();
        assert_eq!(rows.len(), KEEP_ALL);
        assert!(
            rows.iter()
                .enumerate()
                .all(|(i, (s, r))| *s == i as u64 && *r == i as u64)
        );
    }

    #[test]
    fn an_hour_is_held_within_the_bound_and_keeps_its_peaks() {
        let n = 3_600_000u64;
        let spike_at = 2_345_678;
        let mut t = Thinned::default();
        let mut peak = 0;
        for s in 0..n {
            t.push(s, vals(s, spike_at), s);
            peak = peak.max(t.held());
        }
        assert_eq!(t.seen, n);
        let rows = t.finish();
        // Each bucket keeps at most first, last and two per field (3 here);
        // never more than the rows kept whole.
        assert!(peak <= KEEP_ALL + 1, "peak {peak}");
        assert!(rows.len() <= (MAX_BUCKETS + 1) * 8, "{} rows", rows.len());
        assert!(rows.len() >= 2 * MAX_BUCKETS / 2, "{} rows", rows.len());
        // The ends, the single-step spike and the sawtooth's extremes survive.
        assert_eq!(rows.first().map(|r| r.0), Some(0));
        assert_eq!(rows.last().map(|r| r.0), Some(n - 1));
        assert!(rows.iter().any(|r| r.0 == spike_at));
        assert!(rows.iter().any(|r| r.0 % 97 == 96) && rows.iter().any(|r| r.0 % 97 == 0));
        // In step order, each once.
        assert!(rows.windows(2).all(|w| w[0].0 < w[1].0));
    }
}
