//! Turning telemetry rows into plottable point lists.

/// At most this many points per line: enough for a 1200 px wide plot to
/// look exact, few enough that an hour at 1 kHz draws quickly.
pub(crate) const MAX_POINTS: usize = 4000;

/// `(x, y)` for every row, decimated to at most `max` points by keeping the
/// minimum and maximum of each bucket (in time order), so peaks survive.
/// Non-finite points are dropped: they cannot be placed on an axis.
pub(crate) fn decimate<T>(rows: &[T], max: usize, f: impl Fn(&T) -> (f64, f64)) -> Vec<(f64, f64)> {
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    if rows.len() <= max {
        return rows.iter().map(&f).filter(finite).collect();
    }
    let buckets = (max / 2).max(1);
    let size = rows.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets);
    for chunk in rows.chunks(size) {
        let mut lo: Option<(usize, (f64, f64))> = None;
        let mut hi: Option<(usize, (f64, f64))> = None;
        for (i, p) in chunk.iter().map(&f).enumerate().filter(|(_, p)| finite(p)) {
            if lo.is_none_or(|(_, l)| p.1 < l.1) {
                lo = Some((i, p));
            }
            if hi.is_none_or(|(_, h)| p.1 > h.1) {
                hi = Some((i, p));
            }
        }
        match (lo, hi) {
            (Some((il, l)), Some((ih, _))) if il == ih => out.push(l),
            (Some((il, l)), Some((ih, h))) if il < ih => out.extend([l, h]),
            (Some((_, l)), Some((_, h))) => out.extend([h, l]),
            _ => {}
        }
    }
    out
}

/// Running integral of `y(t)` over `(t, y)` samples, each sample held until
/// the next (as the 5 Hz slave command is). Starts at 0 at the first time.
pub(crate) fn running_integral(samples: impl IntoIterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut acc = 0.0;
    let mut prev: Option<(f64, f64)> = None;
    for (t, y) in samples {
        if let Some((t0, y0)) = prev {
            let dt = t - t0;
            // A gap or a NaN must not poison the rest of the curve.
            if dt.is_finite() && y0.is_finite() {
                acc += y0.abs() * dt;
            }
        }
        out.push((t, acc));
        prev = Some((t, y));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_series_pass_through_without_non_finite_points() {
        let rows = [0.0, 1.0, f64::NAN, 3.0];
        let pts = decimate(&rows, 10, |&y| (y, y));
        assert_eq!(pts, [(0.0, 0.0), (1.0, 1.0), (3.0, 3.0)]);
    }

    #[test]
    fn long_series_are_capped_and_keep_the_extremes() {
        let n = 1_000_003;
        let rows: Vec<usize> = (0..n).collect();
        let y = |i: usize| {
            if i == 777_777 {
                50.0
            } else {
                (i as f64 * 1e-3).sin()
            }
        };
        let pts = decimate(&rows, MAX_POINTS, |&i| (i as f64, y(i)));
        assert!(pts.len() <= MAX_POINTS, "{}", pts.len());
        assert!(pts.len() > MAX_POINTS / 2);
        assert!(pts.contains(&(777_777.0, 50.0)), "spike lost");
        assert!(pts.windows(2).all(|w| w[0].0 < w[1].0), "not in time order");
        let min = pts.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        assert!(min < -0.9999);
    }

    #[test]
    fn integral_holds_each_sample() {
        let pts = running_integral([(0.0, -1.0), (0.5, 2.0), (1.0, 0.0), (3.0, 5.0)]);
        assert_eq!(pts, [(0.0, 0.0), (0.5, 0.5), (1.0, 1.5), (3.0, 1.5)]);
        let with_nan = running_integral([(0.0, f64::NAN), (1.0, 1.0), (2.0, 0.0)]);
        assert_eq!(with_nan, [(0.0, 0.0), (1.0, 0.0), (2.0, 1.0)]);
    }
}
