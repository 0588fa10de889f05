//! Pose-level checks of the penalty contact law (docs/method.md, "Contact"), beyond the unit tests in
//! `contact.rs`: the quasi-static chamfer forces over a range of chamfer angles and frictions and
//! for every pairing of chamfers, and the force of one contact swept finely through the
//! chamfer-to-bore edge, where its least-overlap face changes.

use std::f64::consts::PI;

use peginsert_core::ContactLaw;
use peginsert_core::contact::{
    ContactWrench, CornerContact, CornerFrame, PairGeometry, PegState, contact_wrench,
    corner_force, corner_overlap,
};

const DEG: f64 = PI / 180.0;

/// The three pairings of the issue, 20 mm peg in a 20.05 mm bore: a chamfered peg in a sharp
/// hole, a sharp peg in a chamfered hole, both chamfered. Returns the guiding chamfer angle too.
fn pairs(peg_angle: f64, hole_angle: f64, mu: f64) -> [(&'static str, PairGeometry, f64); 3] {
    [
        (
            "peg chamfer",
            PairGeometry::new(0.020, 0.001, peg_angle, 0.02005, 0.0, 45.0 * DEG, mu),
            peg_angle,
        ),
        (
            "hole chamfer",
            PairGeometry::new(0.020, 0.0, 45.0 * DEG, 0.02005, 0.001, hole_angle, mu),
            hole_angle,
        ),
        (
            "both chamfered",
            PairGeometry::new(0.020, 0.001, peg_angle, 0.02005, 0.0005, peg_angle, mu),
            peg_angle,
        ),
    ]
}

fn edge_depth(g: &PairGeometry) -> f64 {
    g.peg_chamfer_height + g.hole_chamfer_height
}

/// Overlap of corner `corner` with side +x (outward normal (1, 0)) at pose `s`.
fn overlap(g: &PairGeometry, s: &PegState, corner: usize) -> CornerContact {
    let frame = CornerFrame::new(g, s.psi);
    corner_overlap::<0>(g, s, frame.corners[corner].0, frame.inv_norm[corner])
}

fn force(
    g: &PairGeometry,
    law: &ContactLaw,
    s: &PegState,
    corner: usize,
) -> (ContactWrench, CornerContact) {
    let frame = CornerFrame::new(g, s.psi);
    let k = overlap(g, s, corner);
    (corner_force::<0>(g, law, s, frame.corners[corner], &k), k)
}

/// The offset x (m) at which `corner` overlaps side +x by `press` at `s.depth`: the overlap
/// grows with x, so bisect.
fn x_for_overlap(g: &PairGeometry, s: PegState, corner: usize, press: f64) -> f64 {
    let (mut lo, mut hi) = (-0.002, 0.002);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if overlap(g, &PegState { x: mid, ..s }, corner).overlap > press {
            hi = mid
        } else {
            lo = mid
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn chamfer_sliding_gives_the_quasi_static_forces_over_angles_and_frictions() {
    // Lateral N (sin a - mu cos a), axial N (cos a + mu sin a): two corners of side +x carry the
    // contact of an aligned peg offset along x, sliding down and inwards along the chamfer with
    // Coulomb friction fully developed.
    let law = ContactLaw {
        stiffness: 1.0e7,
        damping: 0.0,
        friction_velocity: 1e-7,
    };
    let mut checked = 0;
    for alpha in [20.0 * DEG, 30.0 * DEG, 45.0 * DEG, 60.0 * DEG] {
        for mu in [0.0, 0.1, 0.3] {
            if alpha.tan() <= mu + 0.05 {
                continue;
            }
            for (name, g, a) in pairs(alpha, alpha, mu) {
                let d = 0.0004;
                // First contact: bisect the depth.
                let (mut lo, mut hi) = (-0.001, edge_depth(&g));
                for _ in 0..200 {
                    let mid = 0.5 * (lo + hi);
                    let w = contact_wrench(
                        &g,
                        &law,
                        &PegState {
                            x: d,
                            depth: mid,
                            ..Default::default()
                        },
                    );
                    if w.penetration > 0.0 {
                        hi = mid
                    } else {
                        lo = mid
                    }
                }
                let v = 0.01;
                let s = PegState {
                    x: d,
                    depth: hi + 1e-6,
                    vdepth: v,
                    vx: -v / a.tan(),
                    ..Default::default()
                };
                let w = contact_wrench(&g, &law, &s);
                assert!(
                    w.penetration > 0.5e-6 && w.penetration < 1.5e-6,
                    "{name}: {w:?}"
                );
                let n = 2.0 * w.normal_max;
                let (lateral, axial) = (n * (a.sin() - mu * a.cos()), n * (a.cos() + mu * a.sin()));
                let tol = 1e-6 * n;
                assert!(
                    (-w.fx - lateral).abs() < tol,
                    "{name} {alpha} {mu}: lateral {} vs {lateral}",
                    -w.fx
                );
                assert!(
                    (w.fz - axial).abs() < tol,
                    "{name} {alpha} {mu}: axial {} vs {axial}",
                    w.fz
                );
                assert!(w.fy.abs() < tol && w.mz.abs() < tol * 0.01, "{name}: {w:?}");
                checked += 1;
            }
        }
    }
    assert!(checked >= 24, "{checked}");
}

/// Pressed from `press` at the start to twice that at the end of a sweep from `z0` to `z1`.
fn press_at(press: f64, depth: f64, z0: f64, z1: f64) -> f64 {
    press * (1.0 + (depth - z0) / (z1 - z0))
}

/// What [`sweep`] found: the largest step of the corner's |force| and of its force vector between
/// neighbouring poses (N), the force direction's depth component at the two ends, and the least
/// |force| (N).
struct Sweep {
    magnitude_step: f64,
    vector_step: f64,
    top: f64,
    bottom: f64,
    smallest: f64,
}

/// Sweeps one corner through the edge, pressed (`press` to `2 press`) into whichever face is
/// nearest, in `n` steps from half the edge depth to 0.2 mm past it.
fn sweep(
    g: &PairGeometry,
    law: &ContactLaw,
    psi: f64,
    corner: usize,
    press: f64,
    n: usize,
) -> Sweep {
    let (z0, z1) = (0.5 * edge_depth(g), edge_depth(g) + 0.0002);
    let mut largest: f64 = 0.0;
    let mut vector_step: f64 = 0.0;
    let mut previous_f: Option<[f64; 3]> = None;
    let mut previous: Option<f64> = None;
    let mut smallest = f64::INFINITY;
    let mut dirs = (f64::NAN, f64::NAN);
    for i in 0..=n {
        let depth = z0 + (z1 - z0) * i as f64 / n as f64;
        // Sliding down and inwards, turning a little: friction is active in every direction.
        let base = PegState {
            psi,
            depth,
            vx: -0.004,
            vy: 0.001,
            wpsi: 0.02,
            vdepth: 0.005,
            ..Default::default()
        };
        let s = PegState {
            x: x_for_overlap(g, base, corner, press_at(press, depth, z0, z1)),
            ..base
        };
        let (f, k) = force(g, law, &s, corner);
        let mag = (f.fx * f.fx + f.fy * f.fy + f.fz * f.fz).sqrt();
        if let Some(p) = previous {
            largest = largest.max((mag - p).abs());
        }
        if let Some([px, py, pz]) = previous_f {
            let d = [f.fx - px, f.fy - py, f.fz - pz];
            vector_step = vector_step.max((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
        }
        smallest = smallest.min(mag);
        previous = Some(mag);
        previous_f = Some([f.fx, f.fy, f.fz]);
        if i == 0 {
            dirs.0 = k.dir_depth;
        }
        dirs.1 = k.dir_depth;
    }
    assert!(
        smallest > 0.9 * law.stiffness * press,
        "contact lost: {smallest}"
    );
    Sweep {
        magnitude_step: largest,
        vector_step,
        top: dirs.0,
        bottom: dirs.1,
        smallest,
    }
}

#[test]
fn one_contact_force_is_continuous_through_the_chamfer_to_bore_edge() {
    // Without penalty damping and with friction fully developed, a contact's force magnitude is
    // N sqrt(1 + mu^2) with N = k * overlap, and the least overlap is continuous in the pose: the
    // largest step of |f| along a fine sweep shrinks in proportion to the step. (Damping adds
    // c * d(overlap)/dt, whose rate kinks where the face changes; see the next test.)
    let law = ContactLaw {
        stiffness: 1.0e7,
        damping: 0.0,
        friction_velocity: 1e-7,
    };
    let press = 3e-6;
    for (name, g, _) in pairs(45.0 * DEG, 30.0 * DEG, 0.2) {
        for psi in [0.0, 0.003, -0.002] {
            for corner in 0..2 {
                let (a, b) = (
                    sweep(&g, &law, psi, corner, press, 500),
                    sweep(&g, &law, psi, corner, press, 4000),
                );
                let (coarse, top, bottom, fine) =
                    (a.magnitude_step, a.top, a.bottom, b.magnitude_step);
                // The direction turns from the chamfer's normal to the wall's through the edge's
                // fillet: the force vector too is continuous, its step shrinking with the sweep's
                // (a face switched without the fillet jumps by a constant part of |f|).
                let scale = law.stiffness * press;
                assert!(
                    b.vector_step <= a.vector_step / 4.0 + 1e-9 * scale
                        && b.vector_step < 0.1 * scale,
                    "{name}, psi {psi}, corner {corner}: vector step {} -> {} of {scale}",
                    a.vector_step,
                    b.vector_step
                );
                // The sweep starts on a chamfer face and ends on the bore wall.
                assert!(
                    top < -0.3,
                    "{name}, psi {psi}, corner {corner}: starts on dir_depth {top}"
                );
                assert!(
                    bottom == 0.0,
                    "{name}, psi {psi}, corner {corner}: ends on dir_depth {bottom}"
                );
                assert!(
                    fine < 2e-3 * scale,
                    "{name}, psi {psi}, corner {corner}: step {fine} of {scale}"
                );
                assert!(
                    fine <= coarse / 4.0 + 1e-9 * scale,
                    "{name}, psi {psi}, corner {corner}: {coarse} -> {fine}"
                );
            }
        }
    }
}

#[test]
fn with_damping_and_regularised_friction_the_step_at_the_edge_is_bounded() {
    // The damping term c * v . dir and the slip speed change with the force direction where the
    // face changes: a step of at most c |v| plus a small part of N, never a spike.
    let law = ContactLaw {
        stiffness: 1.0e7,
        damping: 400.0,
        friction_velocity: 2e-3,
    };
    let press = 3e-6;
    let speed = (0.004f64.powi(2) + 0.001f64.powi(2) + 0.005f64.powi(2)).sqrt() + 0.02 * 0.0142;
    for (name, g, _) in pairs(45.0 * DEG, 30.0 * DEG, 0.2) {
        for psi in [0.0, 0.003] {
            let Sweep {
                magnitude_step: fine,
                smallest,
                ..
            } = sweep(&g, &law, psi, 0, press, 4000);
            let bound = 2.0 * law.damping * speed + 0.05 * smallest;
            assert!(fine < bound, "{name}, psi {psi}: step {fine} vs {bound}");
        }
    }
}

#[test]
fn aligned_peg_pressed_on_one_side_has_a_continuous_resultant_through_the_edge() {
    // Both corners facing side +x switch face together when the peg is aligned: the resultant
    // |F| of the whole contact wrench is continuous too.
    let law = ContactLaw {
        stiffness: 1.0e7,
        damping: 0.0,
        friction_velocity: 1e-7,
    };
    let press = 3e-6;
    for (name, g, _) in pairs(45.0 * DEG, 30.0 * DEG, 0.2) {
        let steps = |n: usize| {
            let (z0, z1) = (0.5 * edge_depth(&g), edge_depth(&g) + 0.0002);
            let mut previous: Option<f64> = None;
            let mut largest: f64 = 0.0;
            let mut previous_w: Option<[f64; 3]> = None;
            let mut largest_vector: f64 = 0.0;
            for i in 0..=n {
                let depth = z0 + (z1 - z0) * i as f64 / n as f64;
                let base = PegState {
                    depth,
                    vx: -0.004,
                    vdepth: 0.005,
                    ..Default::default()
                };
                let s = PegState {
                    x: x_for_overlap(&g, base, 0, press_at(press, depth, z0, z1)),
                    ..base
                };
                let w = contact_wrench(&g, &law, &s);
                let mag = (w.fx * w.fx + w.fy * w.fy + w.fz * w.fz).sqrt();
                assert!(
                    mag > 1.9 * law.stiffness * press,
                    "{name}: both corners touch"
                );
                // The direction does turn: mostly axial on the chamfer, friction only on the wall.
                if i == 0 {
                    assert!(w.fz > 0.5 * mag, "{name}: {w:?}");
                }
                if i == n {
                    assert!(w.fz < 0.25 * mag, "{name}: {w:?}");
                }
                if let Some(p) = previous {
                    largest = largest.max((mag - p).abs());
                }
                if let Some([px, py, pz]) = previous_w {
                    let d = [w.fx - px, w.fy - py, w.fz - pz];
                    largest_vector =
                        largest_vector.max((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
                }
                previous = Some(mag);
                previous_w = Some([w.fx, w.fy, w.fz]);
            }
            (largest, largest_vector)
        };
        let ((coarse, coarse_vector), (fine, fine_vector)) = (steps(500), steps(4000));
        let scale = law.stiffness * press;
        assert!(
            fine < 4e-3 * scale && fine <= coarse / 4.0 + 1e-9 * scale,
            "{name}: {coarse} -> {fine}"
        );
        // The resultant vector too: it turns through the fillet, its step shrinking with the
        // sweep's.
        assert!(
            fine_vector < 0.2 * scale && fine_vector <= coarse_vector / 4.0 + 1e-9 * scale,
            "{name}: vector {coarse_vector} -> {fine_vector}"
        );
    }
}

#[test]
fn a_yawed_peg_on_two_sides_has_a_continuous_resultant_through_the_edge() {
    // Yawed and offset toward a corner of the hole: the corners meeting sides +x and +y leave
    // the chamfer for the wall at different depths, so one contact turns while the others do
    // not. With the edges taken as fillets of EDGE_BLEND, the resultant vector is continuous:
    // its largest step along a sweep shrinks in proportion to the sweep's step.
    let law = ContactLaw {
        stiffness: 1.0e7,
        damping: 0.0,
        friction_velocity: 1e-7,
    };
    for (name, g, _) in pairs(45.0 * DEG, 30.0 * DEG, 0.2) {
        let steps = |n: usize| {
            let (z0, z1) = (0.5 * edge_depth(&g), edge_depth(&g) + 0.0002);
            let mut previous: Option<(f64, f64, f64)> = None;
            let mut largest: f64 = 0.0;
            let mut touched = 0.0f64;
            for i in 0..=n {
                let depth = z0 + (z1 - z0) * i as f64 / n as f64;
                let base = PegState {
                    depth,
                    psi: 0.003,
                    vx: -0.004,
                    vy: -0.004,
                    vdepth: 0.005,
                    ..Default::default()
                };
                let x = x_for_overlap(&g, base, 0, 3e-6);
                let s = PegState {
                    x,
                    y: x - 2e-6,
                    ..base
                };
                let w = contact_wrench(&g, &law, &s);
                if let Some((px, py, pz)) = previous {
                    let step =
                        ((w.fx - px).powi(2) + (w.fy - py).powi(2) + (w.fz - pz).powi(2)).sqrt();
                    largest = largest.max(step);
                }
                touched = touched.max((w.fx * w.fx + w.fy * w.fy + w.fz * w.fz).sqrt());
                previous = Some((w.fx, w.fy, w.fz));
            }
            (largest, touched)
        };
        let ((coarse, scale), (fine, _)) = (steps(500), steps(4000));
        assert!(scale > 10.0, "{name}: in contact ({scale} N)");
        assert!(
            fine <= coarse / 4.0 + 1e-9 * scale,
            "{name}: {coarse} -> {fine} (of {scale} N)"
        );
    }
}
