//! Split-cycle wingbeat forcing of one wing (Sec. 2.3, Eq. 2.15–2.37).
//!
//! A cycle runs over the phase λ ∈ [0, 2π) and is split at
//! 0, T1, π/2, 3π/2, T2, 2π with T1 = π/2 − ε, T2 = 3π/2 + ε (Eq. 2.28):
//!
//! | segment | λ range | μ(λ) |
//! |---|---|---|
//! | S0 | [0, T1) | a2 sin λ (downstroke amplitude) |
//! | S1 | [T1, π/2) | a2 sin T1 + Δa sin(λ − T1) (patch) |
//! | S2 | [π/2, 3π/2) | a1 sin λ (upstroke amplitude) |
//! | S3 | [3π/2, T2) | a2 sin T2 + Δa sin(λ − T2) (patch) |
//! | S4 | [T2, 2π) | a2 sin λ |
//!
//! with Δa = (a1 − a2 sin T1)/sin(π/2 − T1) (Eq. 2.30 = 2.32). Segments are
//! right-open; with ε = 0 the patches are empty and μ jumps at π/2 and 3π/2.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Which wing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Wing {
    /// Right wing (root at +w/2 on body y).
    Right,
    /// Left wing (root at −w/2 on body y).
    Left,
}

impl Wing {
    /// Both wings, right first (the order of the input vector).
    pub const BOTH: [Wing; 2] = [Wing::Right, Wing::Left];

    /// 0 for the right wing, 1 for the left.
    pub fn index(self) -> usize {
        match self {
            Wing::Right => 0,
            Wing::Left => 1,
        }
    }
}

/// Which of the two force/centre-of-pressure forms of Eq. (2.6)/(2.9) applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stroke {
    /// Downstroke form: the wing moves toward +z (ventral), μ̇ > 0.
    Down,
    /// Upstroke form: the wing moves toward −z, μ̇ < 0.
    Up,
}

/// How the stroke form is chosen inside each segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum StrokeRule {
    /// From the sign of μ̇, so that drag always opposes the motion
    /// (model-notes finding 2; `docs/model.md`). Default.
    #[default]
    Physical,
    /// The thesis's labels of Eq. (2.34)–(2.37): every segment but S2 is a
    /// downstroke, including both patches whatever the sign of Δa.
    Thesis,
}

/// One wing's inputs for one cycle: upstroke amplitude a1, downstroke
/// amplitude a2 (rad, in [0, 1]) and phase rate u = δ̇ (|u| < 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WingInputs {
    /// Upstroke amplitude a1 (rad).
    pub a1: f64,
    /// Downstroke amplitude a2 (rad).
    pub a2: f64,
    /// Phase rate u = δ̇ (dimensionless); the wing's phase advances at ω0 (1 + u).
    pub u: f64,
}

impl WingInputs {
    /// Trim inputs: a1 = a2 = 0.5, u = 0.
    pub const TRIM: WingInputs = WingInputs {
        a1: 0.5,
        a2: 0.5,
        u: 0.0,
    };
}

/// Number of segments of a cycle.
pub const SEGMENTS: usize = 5;

/// The forcing geometry of one cycle: amplitudes, patch width and patch amplitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleShape {
    /// Upstroke amplitude a1 (rad).
    pub a1: f64,
    /// Downstroke amplitude a2 (rad).
    pub a2: f64,
    /// Patch width ε (rad).
    pub eps: f64,
    /// Patch amplitude Δa (rad); 0 when ε = 0 (no patches).
    pub delta_a: f64,
    /// Segment boundaries [0, T1, π/2, 3π/2, T2, 2π].
    pub bounds: [f64; SEGMENTS + 1],
    /// Per segment, μ = offset + amp·sin(λ − shift).
    offset: [f64; SEGMENTS],
    amp: [f64; SEGMENTS],
    shift: [f64; SEGMENTS],
}

/// Continuity patch amplitude Δa = (a1 − a2 sin T1) / sin(π/2 − T1), Eq. (2.30)/(2.33).
pub fn patch_amplitude(a1: f64, a2: f64, eps: f64) -> f64 {
    if eps == 0.0 {
        0.0
    } else {
        let t1 = FRAC_PI_2 - eps;
        (a1 - a2 * t1.sin()) / (FRAC_PI_2 - t1).sin()
    }
}

/// The ε-dependent trigonometry of a cycle's geometry (Eq. 2.28–2.33), computed
/// once per patch width: the segment boundaries and shifts depend on ε only, so
/// a vehicle keeps one of these instead of calling the library at every cycle
/// start and segment boundary. Every value is the same library call on the same
/// argument as before, so cached and fresh results are identical.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PatchTrig {
    /// Patch width ε (rad).
    eps: f64,
    /// T1 = π/2 − ε and T2 = 3π/2 + ε (rad).
    t1: f64,
    t2: f64,
    /// sin T1, sin(π/2 − T1), sin T2.
    sin_t1: f64,
    sin_gap: f64,
    sin_t2: f64,
    /// (sin, cos) of λ − shift at each segment's start λ = bounds\[k\].
    segment_start: [(f64, f64); SEGMENTS],
}

impl PatchTrig {
    /// The trigonometry for patch width `eps` (rad).
    pub fn new(eps: f64) -> Self {
        let mut trig = Self::geometry(eps);
        let (t1, t2) = (trig.t1, trig.t2);
        let bounds = [0.0, t1, FRAC_PI_2, 1.5 * PI, t2];
        let shift = [0.0, t1, 0.0, t2, 0.0];
        trig.segment_start = std::array::from_fn(|k| (bounds[k] - shift[k]).sin_cos());
        trig
    }

    /// What [`CycleShape::with_trig`] reads (the segment starts left unset).
    fn geometry(eps: f64) -> Self {
        let t1 = FRAC_PI_2 - eps;
        let t2 = 1.5 * PI + eps;
        Self {
            eps,
            t1,
            t2,
            sin_t1: t1.sin(),
            sin_gap: (FRAC_PI_2 - t1).sin(),
            sin_t2: t2.sin(),
            segment_start: [(f64::NAN, f64::NAN); SEGMENTS],
        }
    }

    /// Patch width ε (rad).
    pub fn eps(&self) -> f64 {
        self.eps
    }

    /// (sin, cos) of λ − shift at the start of segment `seg` (see [`CycleShape::segment_coeffs`]).
    #[inline]
    pub fn segment_start_sin_cos(&self, seg: usize) -> (f64, f64) {
        self.segment_start[seg]
    }
}

impl CycleShape {
    /// Shape of a cycle with amplitudes a1 (up), a2 (down) and patch width ε: Eq. (2.28)
    /// for the first cycle, Eq. (2.34)/(2.35) for cycle k.
    pub fn new(a1: f64, a2: f64, eps: f64) -> Self {
        Self::with_trig(a1, a2, &PatchTrig::geometry(eps))
    }

    /// [`CycleShape::new`] with the patch width's trigonometry precomputed.
    /// Eq. (2.28), Δa by Eq. (2.30)/(2.33) as in [`patch_amplitude`].
    #[inline]
    pub fn with_trig(a1: f64, a2: f64, trig: &PatchTrig) -> Self {
        let (eps, t1, t2) = (trig.eps, trig.t1, trig.t2);
        let delta_a = if eps == 0.0 {
            0.0
        } else {
            (a1 - a2 * trig.sin_t1) / trig.sin_gap
        };
        Self {
            a1,
            a2,
            eps,
            delta_a,
            bounds: [0.0, t1, FRAC_PI_2, 1.5 * PI, t2, TAU],
            offset: [0.0, a2 * trig.sin_t1, 0.0, a2 * trig.sin_t2, 0.0],
            amp: [a2, delta_a, a1, delta_a, a2],
            shift: [0.0, t1, 0.0, t2, 0.0],
        }
    }

    /// Index of the (right-open) segment containing λ ∈ [0, 2π); empty segments
    /// are skipped. λ ≥ 2π maps to the last segment.
    pub fn segment_of(&self, lambda: f64) -> usize {
        (0..SEGMENTS)
            .find(|&i| lambda < self.bounds[i + 1])
            .unwrap_or(SEGMENTS - 1)
    }

    /// Wing position μ(λ) (rad) evaluated with the formula of segment `seg`
    /// (valid on the closed segment, so boundary values come from the chosen side).
    /// Eq. (2.34)/(2.35).
    #[inline]
    pub fn mu_in(&self, seg: usize, lambda: f64) -> f64 {
        self.offset[seg] + self.amp[seg] * (lambda - self.shift[seg]).sin()
    }

    /// dμ/dλ with the formula of segment `seg`; μ̇ = dμ/dλ · ω0 (1 + u). Eq. (2.36)/(2.37).
    #[inline]
    pub fn dmu_dlambda_in(&self, seg: usize, lambda: f64) -> f64 {
        self.amp[seg] * (lambda - self.shift[seg]).cos()
    }

    /// μ and dμ/dλ of segment `seg` at λ (Eq. 2.34–2.37), sharing one sin/cos
    /// evaluation.
    #[inline]
    pub fn mu_and_slope_in(&self, seg: usize, lambda: f64) -> (f64, f64) {
        let (s, c) = (lambda - self.shift[seg]).sin_cos();
        (self.offset[seg] + self.amp[seg] * s, self.amp[seg] * c)
    }

    /// Coefficients (offset, amplitude, shift) of segment `seg`:
    /// μ = offset + amplitude·sin(λ − shift).
    #[inline]
    pub fn segment_coeffs(&self, seg: usize) -> (f64, f64, f64) {
        (self.offset[seg], self.amp[seg], self.shift[seg])
    }

    /// μ(λ) in the segment containing λ.
    pub fn mu(&self, lambda: f64) -> f64 {
        self.mu_in(self.segment_of(lambda), lambda)
    }

    /// The force form used in segment `seg` under `rule` (thesis: the up/down
    /// labels of Eq. 2.34–2.37; physical: the sign of μ̇, docs/model.md
    /// Deviation 1); `None` where μ̇ ≡ 0 (a patch with Δa = 0, or a zero
    /// amplitude), where the loads vanish.
    pub fn stroke_in(&self, seg: usize, rule: StrokeRule) -> Option<Stroke> {
        let amp = self.amp[seg];
        if amp == 0.0 {
            return None;
        }
        match rule {
            StrokeRule::Thesis => Some(if seg == 2 { Stroke::Up } else { Stroke::Down }),
            StrokeRule::Physical => {
                // Sign of dμ/dλ inside the segment: cos λ > 0 on S0/S4, < 0 on S2,
                // cos(λ − T) > 0 on the patches, so the sign is that of the amplitude
                // times the segment's cosine sign.
                let cos_sign = if seg == 2 { -1.0 } else { 1.0 };
                Some(if amp * cos_sign > 0.0 {
                    Stroke::Down
                } else {
                    Stroke::Up
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn position_continuous_at_every_boundary_for_positive_eps() {
        for &(a1, a2, eps) in &[
            (0.5, 0.5, 0.1),
            (0.3, 0.7, 0.1),
            (0.9, 0.2, 0.05),
            (0.4, 0.6, 0.2),
        ] {
            let s = CycleShape::new(a1, a2, eps);
            for b in 1..SEGMENTS {
                let lam = s.bounds[b];
                let left = s.mu_in(b - 1, lam);
                let right = s.mu_in(b, lam);
                assert!(
                    (left - right).abs() < 1e-14,
                    "jump {} at bound {b}",
                    left - right
                );
            }
            // Periodic: μ(2π⁻) = μ(0).
            assert!((s.mu_in(4, TAU) - s.mu_in(0, 0.0)).abs() < 1e-15);
            // Peaks: μ(π/2) = a1, μ(3π/2) = −a1 (Eq. 2.29, 2.31).
            assert!((s.mu_in(2, FRAC_PI_2) - a1).abs() < 1e-15);
            assert!((s.mu_in(2, 1.5 * PI) + a1).abs() < 1e-15);
        }
    }

    #[test]
    fn stroke_rule_follows_sign_of_mu_dot() {
        // a1 < a2 cos(eps): the wing moves backwards inside the patches.
        let s = CycleShape::new(0.3, 0.6, 0.1);
        assert!(s.delta_a < 0.0);
        for seg in 0..SEGMENTS {
            let mid = 0.5 * (s.bounds[seg] + s.bounds[seg + 1]);
            let slope = s.dmu_dlambda_in(seg, mid);
            let want = if slope > 0.0 {
                Stroke::Down
            } else {
                Stroke::Up
            };
            assert_eq!(
                s.stroke_in(seg, StrokeRule::Physical),
                Some(want),
                "segment {seg}"
            );
        }
        assert_eq!(s.stroke_in(1, StrokeRule::Thesis), Some(Stroke::Down));
        assert_eq!(s.stroke_in(2, StrokeRule::Thesis), Some(Stroke::Up));
    }

    /// The cached trigonometry gives the same bits as the library calls it replaces.
    #[test]
    fn patch_trig_equals_fresh_library_values() {
        for eps in [0.0, 0.05, 0.1, 0.2, 0.37] {
            let trig = PatchTrig::new(eps);
            for (a1, a2) in [(0.5, 0.5), (0.3, 0.7), (0.9, 0.2), (0.0, 1.0)] {
                let s = CycleShape::with_trig(a1, a2, &trig);
                let t1 = FRAC_PI_2 - eps;
                let t2 = 1.5 * PI + eps;
                assert_eq!(s.delta_a, patch_amplitude(a1, a2, eps));
                assert_eq!(s.offset, [0.0, a2 * t1.sin(), 0.0, a2 * t2.sin(), 0.0]);
                for seg in 0..SEGMENTS {
                    let (_, _, shift) = s.segment_coeffs(seg);
                    assert_eq!(
                        trig.segment_start_sin_cos(seg),
                        (s.bounds[seg] - shift).sin_cos()
                    );
                }
            }
        }
    }

    #[test]
    fn eps_zero_has_empty_patches() {
        let s = CycleShape::new(0.4, 0.6, 0.0);
        assert_eq!(s.segment_of(FRAC_PI_2), 2);
        assert_eq!(s.segment_of(1.5 * PI), 4);
        assert_eq!(s.segment_of(0.0), 0);
    }
}
