//! The kernels give the same bits on every instruction set. In a binary of its own because
//! `Isa::select` is process-wide.

mod common;

use common::{POSE, Rng, adept_params, grid, simulate, simulate_with};
use peginsert_core::lanes::Isa;
use peginsert_core::{Integrator, Scara, Tolerances, WrenchFrame};

#[test]
fn portable_and_detected_instruction_sets_give_identical_bits() {
    let mut p = adept_params();
    p.servo_integral = [50.0, 20.0, 0.5];
    p.coulomb_friction = [0.5, 0.2, 0.01];
    p.friction_velocity = 1.0;
    let robots = [
        Scara::try_new(adept_params()).unwrap(),
        Scara::try_new(p).unwrap(),
    ];
    let mut rng = Rng::new(21);
    let mut q0s: Vec<[f64; 3]> = (0..11)
        .map(|_| rng.vec3([-2.0, -2.4, -4.0], [2.0, 2.4, 4.0]))
        .collect();
    let mut wrenches: Vec<[f64; 3]> = (0..11)
        .map(|_| rng.vec3([-60.0, -60.0, -6.0], [60.0, 60.0, 6.0]))
        .collect();
    q0s[0] = POSE;
    q0s[3] = [0.0, 1.5, 4.5];
    wrenches[3] = [0.0, 0.0, 200.0];
    let g = grid(1e-4, 0.02, 4);
    let best = Isa::detect();
    let mut isas = vec![Isa::Portable, best];
    if best == Isa::Avx512 {
        isas.push(Isa::Avx2);
    }
    let runs: Vec<_> =
        isas.iter()
            .map(|&isa| {
                assert_eq!(Isa::select(isa), isa);
                assert_eq!(Isa::current(), isa);
                let adaptive = Integrator::Adaptive(Tolerances {
                    rtol: 1e-6,
                    atol: 1e-9,
                    force_tol: 0.5,
                });
                robots
                    .iter()
                    .flat_map(|r| {
                        [WrenchFrame::Hand, WrenchFrame::Base]
                            .map(|f| simulate(r, &q0s, &wrenches, f, &g))
                    })
                    .chain(robots.iter().map(|r| {
                        simulate_with(r, &q0s, &wrenches, WrenchFrame::Hand, &g, adaptive)
                    }))
                    .collect::<Vec<_>>()
            })
            .collect();
    Isa::select(best);
    for (isa, run) in isas.iter().zip(&runs).skip(1) {
        for (a, b) in runs[0].iter().zip(run) {
            assert_eq!(a.status, b.status, "{isa:?}");
            for i in 0..a.n {
                assert_eq!(a.case_bits(i), b.case_bits(i), "{isa:?}, case {i}");
            }
        }
    }
    assert_eq!(
        runs[0][0].status[3],
        peginsert_core::Status::JointLimit as u8
    );
}
