//! Cycle integrals by Gauss–Legendre quadrature on every segment separately
//! (the loads are analytic inside a segment and jump in slope at its ends).

use std::num::NonZeroUsize;
use std::sync::LazyLock;

use gauss_quad::GaussLegendre;

use crate::wingbeat::{CycleShape, SEGMENTS};

/// Nodes per segment: the integrands are entire functions of λ on each
/// segment, so 40 nodes reach round-off on segments up to π long.
const NODES: usize = 40;

static RULE: LazyLock<Vec<(f64, f64)>> = LazyLock::new(|| {
    let degree = NonZeroUsize::new(NODES).unwrap_or(NonZeroUsize::MIN);
    GaussLegendre::new(degree).as_node_weight_pairs().to_vec()
});

/// ∫ f(seg, λ) dλ over one cycle [0, 2π) of `shape`, summed segment by segment;
/// `f` receives the segment index so it can use that segment's formulas up to
/// its ends. Empty segments (ε = 0 patches) are skipped.
pub fn integrate_cycle<const K: usize>(
    shape: &CycleShape,
    mut f: impl FnMut(usize, f64) -> [f64; K],
) -> [f64; K] {
    let mut acc = [0.0; K];
    for seg in 0..SEGMENTS {
        let (a, b) = (shape.bounds[seg], shape.bounds[seg + 1]);
        if b <= a {
            continue;
        }
        let half = 0.5 * (b - a);
        let mid = 0.5 * (a + b);
        for &(x, w) in RULE.iter() {
            let v = f(seg, mid + half * x);
            for k in 0..K {
                acc[k] += half * w * v[k];
            }
        }
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    #[test]
    fn integrates_trigonometric_moments_exactly() {
        let shape = CycleShape::new(0.5, 0.5, 0.1);
        let [i0, i1] = integrate_cycle(&shape, |_, l| [l.cos().powi(2), (0.5 * l.sin()).cos()]);
        assert!((i0 - TAU / 2.0).abs() < 1e-14);
        // ∫_0^{2π} cos(a sin λ) dλ = 2π J0(a)
        assert!((i1 - TAU * libm::j0(0.5)).abs() < 1e-13);
    }
}
