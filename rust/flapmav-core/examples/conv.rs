use flapmav_core::{Integrator, SimConfig, Until, Vehicle, VehicleParams};
fn run(n: u32, integ: Integrator, eps: f64) -> [f64; 12] {
    let cfg = SimConfig { steps_per_beat: n, integrator: integ, ..SimConfig::default() };
    let p = VehicleParams { patch_width_rad: eps, ..VehicleParams::nominal() };
    let mut v = Vehicle::new(p, [0.0; 12]).unwrap();
    v.set_inputs(&[0.0, 0.0, 0.5, 0.5, 0.5, 0.5]).unwrap();
    v.advance(&cfg, Until::Time(0.25), None);
    *v.state()
}
fn err(a: &[f64; 12], b: &[f64; 12]) -> f64 {
    let d = ((a[0]-b[0]).powi(2)+(a[1]-b[1]).powi(2)+(a[2]-b[2]).powi(2)).sqrt();
    d / (b[0]*b[0]+b[1]*b[1]+b[2]*b[2]).sqrt()
}
fn main() {
    for eps in [0.1, 0.05] {
        let r = run(2048, Integrator::Rk4, eps);
        let r2 = run(1024, Integrator::ImpulseRk4, eps);
        println!("eps {eps}: ref pos {:?}; split1024 vs rk2048 {:.2e}", &r[..3], err(&r2, &r));
        for n in [8u32, 10, 12, 16, 20, 24, 32, 48, 64, 80] {
            println!("n {n:4}  rk4 {:.3e}  split {:.3e}", err(&run(n, Integrator::Rk4, eps), &r), err(&run(n, Integrator::ImpulseRk4, eps), &r));
        }
    }
}
#[allow(dead_code)]
pub fn timing() {}
