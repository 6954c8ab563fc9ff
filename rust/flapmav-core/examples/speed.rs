use flapmav_core::{Integrator, SimConfig, Until, Vehicle, VehicleParams};
use std::time::Instant;
fn main() {
    let only: Option<String> = std::env::args().nth(1);
    for (integ, n) in [(Integrator::Rk4, 80u32), (Integrator::ImpulseRk4, 16), (Integrator::ImpulseRk4, 20)] {
        if let Some(o) = &only { if *o != format!("{integ:?}{n}") { continue; } }
        let cfg = SimConfig { steps_per_beat: n, integrator: integ, ..SimConfig::default() };
        let mut v = Vehicle::new(VehicleParams::nominal(), [0.0; 12]).unwrap();
        let t = Instant::now();
        let beats = 20000;
        for k in 0..beats {
            let d = 1e-3 * ((k % 7) as f64 - 3.0);
            v.set_inputs(&[d, -d, 0.5 + d, 0.5, 0.5, 0.5 - d]).unwrap();
            v.advance(&cfg, Until::RightCycles(1), None);
            if v.divergence().is_some() { v.reset([0.0;12]).unwrap(); }
        }
        let dt = t.elapsed().as_secs_f64();
        println!("{integ:?} n={n}: {:.2} us/beat", dt / beats as f64 * 1e6);
    }
}
