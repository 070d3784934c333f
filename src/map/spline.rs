//! One-dimensional monotone piecewise-cubic Hermite interpolation (PCHIP) and the
//! cubic Hermite basis shared with the bicubic grid patches.
//!
//! The node slopes follow Fritsch & Carlson (1980) in the weighted-harmonic-mean form
//! of Fritsch & Butland (1984), with the shape-preserving three-point end formula
//! (the same choice as SciPy's `PchipInterpolator`). On every interval the
//! interpolant is monotone, so it never leaves the range of the two knot values it
//! joins (no overshoot), and it is C¹ because neighbouring intervals share the node
//! value and slope.

/// Cubic Hermite basis on `[x0, x1]` at `x`.
///
/// Returns the weights of `[y0, d0, y1, d1]` (values and slopes at the two ends) and
/// the derivatives of those weights with respect to `x`, so that
/// `f(x) = Σ w[k]·c[k]` and `f'(x) = Σ dw[k]·c[k]`.
pub(crate) fn hermite_basis(x: f64, x0: f64, x1: f64) -> ([f64; 4], [f64; 4]) {
    let h = x1 - x0;
    let t = (x - x0) / h;
    let t2 = t * t;
    let t3 = t2 * t;
    let w = [
        2.0 * t3 - 3.0 * t2 + 1.0,
        h * (t3 - 2.0 * t2 + t),
        -2.0 * t3 + 3.0 * t2,
        h * (t3 - t2),
    ];
    let dw = [
        (6.0 * t2 - 6.0 * t) / h,
        3.0 * t2 - 4.0 * t + 1.0,
        (-6.0 * t2 + 6.0 * t) / h,
        3.0 * t2 - 2.0 * t,
    ];
    (w, dw)
}

/// Index `k` of the interval `[x[k], x[k+1]]` that contains `v` (end intervals for
/// points outside). `x` must have at least two strictly increasing entries.
pub(crate) fn interval(x: &[f64], v: f64) -> usize {
    let n = x.len();
    let k = x.partition_point(|&xk| xk <= v);
    k.saturating_sub(1).min(n - 2)
}

/// PCHIP node slopes for strictly increasing `x` (at least two points) and values `y`.
pub(crate) fn pchip_slopes(x: &[f64], y: &[f64]) -> Vec<f64> {
    let n = x.len();
    debug_assert!(n >= 2 && y.len() == n);
    let h: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
    let delta: Vec<f64> = (0..n - 1).map(|k| (y[k + 1] - y[k]) / h[k]).collect();
    if n == 2 {
        return vec![delta[0], delta[0]];
    }
    let mut d = vec![0.0; n];
    for k in 1..n - 1 {
        let (a, b) = (delta[k - 1], delta[k]);
        if a == 0.0 || b == 0.0 || (a > 0.0) != (b > 0.0) {
            d[k] = 0.0;
        } else {
            let w1 = 2.0 * h[k] + h[k - 1];
            let w2 = h[k] + 2.0 * h[k - 1];
            d[k] = (w1 + w2) / (w1 / a + w2 / b);
        }
    }
    d[0] = end_slope(h[0], h[1], delta[0], delta[1]);
    d[n - 1] = end_slope(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
    d
}

/// Shape-preserving one-sided three-point slope at an end node.
fn end_slope(h0: f64, h1: f64, d0: f64, d1: f64) -> f64 {
    let d = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
    if d.signum() != d0.signum() || d0 == 0.0 {
        0.0
    } else if d0.signum() != d1.signum() && d.abs() > 3.0 * d0.abs() {
        3.0 * d0
    } else {
        d
    }
}

/// A monotone piecewise-cubic Hermite interpolant through validated knots.
#[derive(Debug, Clone)]
pub(crate) struct Pchip {
    x: Vec<f64>,
    y: Vec<f64>,
    d: Vec<f64>,
}

impl Pchip {
    /// Builds the interpolant. `x` must be finite, strictly increasing with at least
    /// two entries and `y` finite of the same length (the caller validates).
    pub(crate) fn new(x: Vec<f64>, y: Vec<f64>) -> Self {
        let d = pchip_slopes(&x, &y);
        Self { x, y, d }
    }

    /// Value and derivative at `v`, which the caller keeps inside `[x_first, x_last]`
    /// (outside, the end cubic is extended).
    pub(crate) fn eval(&self, v: f64) -> (f64, f64) {
        self.eval_on(interval(&self.x, v), v)
    }

    /// Value and derivative of the cubic of interval `k` at `v`.
    pub(crate) fn eval_on(&self, k: usize, v: f64) -> (f64, f64) {
        let (w, dw) = hermite_basis(v, self.x[k], self.x[k + 1]);
        let c = [self.y[k], self.d[k], self.y[k + 1], self.d[k + 1]];
        let f = w.iter().zip(&c).map(|(a, b)| a * b).sum();
        let df = dw.iter().zip(&c).map(|(a, b)| a * b).sum();
        (f, df)
    }

    /// The knot abscissae.
    #[cfg(test)]
    pub(crate) fn knots_x(&self) -> &[f64] {
        &self.x
    }

    /// The knot values.
    #[cfg(test)]
    pub(crate) fn knots_y(&self) -> &[f64] {
        &self.y
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample() -> Pchip {
        Pchip::new(
            vec![0.0, 0.05, 0.15, 0.3, 0.45, 0.6, 1.0],
            vec![0.3, 0.6, 1.0, 0.63, 1.0, 0.8, 0.5],
        )
    }

    #[test]
    fn passes_through_knots() {
        let p = sample();
        for (k, (&x, &y)) in p.knots_x().iter().zip(p.knots_y()).enumerate() {
            let (f, _) = p.eval(x);
            assert!((f - y).abs() < 1e-14, "knot {k}: {f} vs {y}");
        }
    }

    #[test]
    fn is_c1_at_knots() {
        let p = sample();
        let x = p.knots_x().to_vec();
        for (k, &xk) in x.iter().enumerate().take(x.len() - 1).skip(1) {
            let (fl, dl) = p.eval_on(k - 1, xk);
            let (fr, dr) = p.eval_on(k, xk);
            assert!((fl - fr).abs() < 1e-14, "value jump at knot {k}");
            assert!(
                (dl - dr).abs() < 1e-12 * (1.0 + dl.abs()),
                "slope jump at knot {k}: {dl} vs {dr}"
            );
        }
    }

    #[test]
    fn two_knots_is_linear_and_flat_stays_flat() {
        let p = Pchip::new(vec![0.0, 1.0], vec![0.2, 0.6]);
        let (f, d) = p.eval(0.25);
        assert!((f - 0.3).abs() < 1e-15 && (d - 0.4).abs() < 1e-15);
        let q = Pchip::new(vec![-1.0, 0.0, 1.0], vec![1.0, 1.0, 1.0]);
        for i in 0..=20 {
            let (f, d) = q.eval(-1.0 + 0.1 * i as f64);
            assert_eq!((f, d), (1.0, 0.0));
        }
    }

    #[test]
    fn derivative_matches_central_differences() {
        let p = sample();
        for i in 1..200 {
            let v = i as f64 / 200.0 + 1e-3;
            let h = 1e-7;
            let num = (p.eval(v + h).0 - p.eval(v - h).0) / (2.0 * h);
            let (_, d) = p.eval(v);
            assert!(
                (num - d).abs() < 1e-5 * (1.0 + d.abs()),
                "at {v}: {d} vs {num}"
            );
        }
    }

    fn knots() -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
        prop::collection::vec((0.01f64..1.0, 0.01f64..1.0), 2..10).prop_map(|pairs| {
            let mut x = 0.0;
            let mut xs = Vec::new();
            let mut ys = Vec::new();
            for (dx, y) in pairs {
                xs.push(x);
                ys.push(y);
                x += dx;
            }
            (xs, ys)
        })
    }

    proptest! {
        #[test]
        fn never_overshoots_knot_values((xs, ys) in knots(), frac in 0.0f64..1.0) {
            let p = Pchip::new(xs.clone(), ys.clone());
            for k in 0..xs.len() - 1 {
                let v = xs[k] + frac * (xs[k + 1] - xs[k]);
                let (f, _) = p.eval(v);
                let lo = ys[k].min(ys[k + 1]);
                let hi = ys[k].max(ys[k + 1]);
                prop_assert!(f >= lo - 1e-12 && f <= hi + 1e-12,
                    "interval {}: f({}) = {} outside [{}, {}]", k, v, f, lo, hi);
            }
        }

        #[test]
        fn slopes_agree_across_knots((xs, ys) in knots()) {
            let p = Pchip::new(xs.clone(), ys);
            for (k, &xk) in xs.iter().enumerate().take(xs.len() - 1).skip(1) {
                let (fl, dl) = p.eval_on(k - 1, xk);
                let (fr, dr) = p.eval_on(k, xk);
                prop_assert!((fl - fr).abs() < 1e-12);
                prop_assert!((dl - dr).abs() < 1e-9 * (1.0 + dl.abs()));
            }
        }
    }
}
