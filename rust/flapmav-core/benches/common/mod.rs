//! The benchmark workload shared by the criterion benches and the profiling probe.

/// Inputs of vehicle i at wingbeat k: small per-vehicle, per-beat changes (both
/// wings' rates and amplitudes differ, so their segment boundaries interleave).
pub fn inputs(n: usize, k: usize) -> Vec<[f64; 6]> {
    (0..n)
        .map(|i| {
            let s = ((i * 7 + k * 3) as f64 * 0.37).sin();
            [
                0.01 * s,
                -0.01 * s,
                0.5 + 0.01 * s,
                0.5 - 0.01 * s,
                0.5,
                0.5,
            ]
        })
        .collect()
}
