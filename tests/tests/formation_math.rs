//! The mathematics of Section 3, checked on the team-level model (`formation::math`), in f64:
//! eq. 21 against the iteration, Theorem 1 both ways, the exact |1 - ε| contraction of every
//! pair, ε = 1 in one slot, the paper's 50-robot circle, loss, a robot that dies, travel.

// Matrix-style index loops read as the equations do.
#![allow(clippy::needless_range_loop)]

use firmware_core::formation::{Formation, Operator, math};
use firmware_core::rng::Rng;
use nalgebra::{DMatrix, Vector2};
use proptest::prelude::*;
use protocol::Shape;

type V = Vector2<f64>;

fn random_team(rng: &mut Rng, n: usize, spread: f64) -> Vec<V> {
    (0..n)
        .map(|_| V::new(rng.uniform() as f64 * spread, rng.uniform() as f64 * spread))
        .collect()
}

fn formation_f64(shape: Shape, n: usize, scale: f32) -> Vec<V> {
    Formation::new(shape, n, scale)
        .unwrap()
        .offsets()
        .iter()
        .map(|f| V::new(f.x as f64, f.y as f64))
        .collect()
}

/// I + εL_r with L_r = -I + E_r (eq. 16; the ⊗ I_n is applied per coordinate).
fn factor(n: usize, r: usize, eps: f64) -> DMatrix<f64> {
    let mut l = -DMatrix::<f64>::identity(n, n);
    for i in 0..n {
        l[(i, r)] += 1.0;
    }
    DMatrix::identity(n, n) + l * eps
}

fn coords(x: &[V], k: usize) -> nalgebra::DVector<f64> {
    nalgebra::DVector::from_iterator(x.len(), x.iter().map(|v| v[k]))
}

/// Eqs. 11, 13 and 15 (and every other slot of a period): one slot of `math::slot` is
/// X_t = (I + εL_r) X_{t-1} - εL_r f, the broadcaster r = 1, 2, ..., N in turn.
#[test]
fn eqs_11_to_15_each_slot_is_the_matrix_step() {
    let mut rng = Rng::new(1115);
    for &(n, eps) in &[(2usize, 0.3f64), (3, 0.5), (6, 1.2), (9, 0.05), (16, 1.95)] {
        let f = formation_f64(Shape::Rectangle, n, 1.5);
        let mut x = random_team(&mut rng, n, 8.0);
        for r in 0..n {
            let before = x.clone();
            math::slot(&mut x, &f, r, eps).unwrap();
            let a = factor(n, r, eps);
            let l = (&a - DMatrix::<f64>::identity(n, n)) / eps; // L_r
            for k in 0..2 {
                let want = &a * coords(&before, k) - &l * coords(&f, k) * eps;
                for i in 0..n {
                    assert!(
                        (want[i] - x[i][k]).abs() < 1e-9,
                        "n={n} eps={eps} r={r} i={i}: {} vs {}",
                        want[i],
                        x[i][k]
                    );
                }
            }
        }
    }
}

#[test]
fn eq_21_closed_form_matches_the_iteration() {
    let mut rng = Rng::new(21);
    for &(n, eps) in &[(2usize, 0.3f64), (4, 0.2), (7, 1.5), (12, 0.9), (5, 1.9)] {
        let f = formation_f64(Shape::Circle, n, 1.0);
        let x0 = random_team(&mut rng, n, 10.0);
        let mut x = x0.clone();
        let mut a = DMatrix::<f64>::identity(n, n);
        let mut v = vec![0.0; n];
        for t in 1..=(3 * n as u64 + 2) {
            let r = math::broadcaster(t, n);
            math::slot(&mut x, &f, r, eps).unwrap();
            a = factor(n, r, eps) * a; // A_t = Π (I + εL_r(i)), latest on the left
            // X_t = A_t (X_0 - f) + f, per coordinate.
            for k in 0..2 {
                let z0 = coords(&x0, k) - coords(&f, k);
                let xt = &a * z0 + coords(&f, k);
                for i in 0..n {
                    assert!(
                        (xt[i] - x[i][k]).abs() < 1e-9,
                        "n={n} eps={eps} t={t} i={i}: {} vs {}",
                        xt[i],
                        x[i][k]
                    );
                }
            }
            // The product form A_t = (1-ε)^t I + 1 v_tᵀ (module doc of `math`).
            let scalar = math::product_form(eps, (1..=t).map(|s| math::broadcaster(s, n)), &mut v);
            let pf = DMatrix::identity(n, n) * scalar + DMatrix::from_fn(n, n, |_, j| v[j]);
            assert!((&pf - &a).abs().max() < 1e-12, "product form at t={t}");
            assert!((scalar - (1.0 - eps).powi(t as i32)).abs() < 1e-12);
        }
    }
}

#[test]
fn one_period_has_eigenvalues_one_and_one_minus_epsilon_to_the_n() {
    // A_N = (1-ε)^N I + 1 v_Nᵀ: eigenvalue 1 (eigenvector 1, the translation c) once and
    // (1-ε)^N with multiplicity N - 1 (the disagreements): Theorem 1 iff |1 - ε| < 1.
    for &(n, eps) in &[(4usize, 0.2f64), (6, 0.7), (5, 1.6)] {
        let mut a = DMatrix::<f64>::identity(n, n);
        for r in 0..n {
            a = factor(n, r, eps) * a;
        }
        // Check the eigenvectors directly (a QR/Schur iteration need not terminate on a
        // repeated eigenvalue): every w with vᵀw = 0 is scaled by (1-ε)^N.
        let mut v = vec![0.0; n];
        let small = math::product_form(eps, 0..n, &mut v);
        assert!((small - (1.0 - eps).powi(n as i32)).abs() < 1e-15);
        assert!(v[0].abs() > 1e-9);
        for j in 1..n {
            let mut w = nalgebra::DVector::zeros(n);
            w[j] = v[0];
            w[0] = -v[j];
            assert!(
                (&a * &w - &w * small).abs().max() < 1e-12,
                "n={n} eps={eps} w_{j}"
            );
        }
        // And 1 is an eigenvector for 1: a common translation is never corrected.
        let one = nalgebra::DVector::from_element(n, 1.0);
        assert!((&a * &one - &one).abs().max() < 1e-12);
    }
}

/// Slot by slot, every pair's disagreement (not just the broadcaster's) is multiplied by the
/// signed factor (1 - ε), exactly; the operator (α, q) only sets the starting x̄.
fn check_every_pair_scales(n: usize, eps: f64, seed: u64, slots: u64) -> Result<(), TestCaseError> {
    let mut rng = Rng::new(seed);
    let f = formation_f64(Shape::Grid, n, 1.5);
    // Physical positions through the operator with random α, q: x̄ = (1 + α e^-q) x.
    let mut x: Vec<V> = random_team(&mut rng, n, 20.0)
        .into_iter()
        .map(|p| {
            let op = Operator::new_checked(rng.uniform_in(-0.2, 0.2)).unwrap();
            let k = op.factor(rng.uniform_in(0.1, 0.8)).unwrap().value() as f64;
            p * k
        })
        .collect();
    for t in 1..=slots {
        let before: Vec<V> = x.iter().zip(&f).map(|(a, b)| a - b).collect();
        math::slot(&mut x, &f, math::broadcaster(t, n), eps).unwrap();
        let after: Vec<V> = x.iter().zip(&f).map(|(a, b)| a - b).collect();
        for i in 0..n {
            for j in 0..n {
                let want = (before[i] - before[j]) * (1.0 - eps);
                let got = after[i] - after[j];
                prop_assert!(
                    (got - want).norm() <= 1e-9 * (1.0 + want.norm()),
                    "t={t} pair ({i},{j}): {got:?} vs {want:?}"
                );
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn every_pair_shrinks_by_exactly_one_minus_epsilon(
        n in 2usize..10, eps in 0.01f64..1.99, seed in any::<u64>(),
    ) {
        check_every_pair_scales(n, eps, seed, 2 * n as u64)?;
    }

    /// Theorem 1, forward: 0 < ε < 2 converges, D_t = |1-ε|^t D_0 exactly, and the centre is
    /// c = Σ_s ε (1-ε)^s z_{r(s+1)}(0).
    #[test]
    fn theorem_1_converges_inside_zero_two(
        n in 2usize..16, eps in 0.05f64..1.95, seed in any::<u64>(),
        shape in prop::sample::select(Shape::NAMED.to_vec()),
    ) {
        let mut rng = Rng::new(seed);
        let f = formation_f64(shape, n, 1.0);
        let x0 = random_team(&mut rng, n, 10.0);
        let z0: Vec<V> = x0.iter().zip(&f).map(|(a, b)| a - b).collect();
        let d0 = math::disagreement(&x0, &f);
        let rate = (1.0 - eps).abs();
        let slots = ((1e-9f64).ln() / rate.ln()).ceil().max(1.0) as u64;
        let mut x = x0.clone();
        let mut c = V::zeros();
        for t in 1..=slots {
            let r = math::broadcaster(t, n);
            c += z0[r] * (eps * (1.0 - eps).powi(t as i32 - 1));
            math::slot(&mut x, &f, r, eps).unwrap();
            let d = math::disagreement(&x, &f);
            let want = rate.powi(t as i32) * d0;
            prop_assert!((d - want).abs() <= 1e-9 * d0, "t={t}: D={d} want {want}");
        }
        // In formation around c: X_t - 1 ⊗ c → f.
        for (xi, fi) in x.iter().zip(&f) {
            prop_assert!((xi - fi - c).norm() < 1e-6 * (1.0 + d0), "{:?}", xi - fi - c);
        }
    }

    /// Theorem 1, converse: ε ≤ 0 or ε ≥ 2 never converges (from outside the formation).
    #[test]
    fn theorem_1_fails_outside_zero_two(
        n in 2usize..12, seed in any::<u64>(),
        eps in prop_oneof![-1.5f64..=0.0, 2.0f64..3.5],
    ) {
        let mut rng = Rng::new(seed);
        let f = formation_f64(Shape::Circle, n, 1.0);
        let mut x = random_team(&mut rng, n, 10.0);
        let d0 = math::disagreement(&x, &f);
        prop_assume!(d0 > 1e-6);
        for t in 1..=(5 * n as u64) {
            math::slot(&mut x, &f, math::broadcaster(t, n), eps).unwrap();
            let d = math::disagreement(&x, &f);
            // |1 - ε| ≥ 1: the disagreement never shrinks, so never reaches the formation.
            prop_assert!(d >= d0 * (1.0 - 1e-9), "t={t}: {d} < {d0}");
            prop_assert!((d - (1.0 - eps).abs().powi(t as i32) * d0).abs() <= 1e-9 * d.max(d0));
        }
    }
}

#[test]
fn epsilon_one_reaches_the_formation_in_one_slot() {
    for n in [2usize, 4, 8, 50] {
        let mut rng = Rng::new(n as u64);
        let f = formation_f64(Shape::Circle, n, 1.0);
        let mut x = random_team(&mut rng, n, 30.0);
        let z1 = x[0] - f[0];
        math::slot(&mut x, &f, 0, 1.0).unwrap();
        assert!(math::disagreement(&x, &f) < 1e-12, "n={n}");
        // Leader-following: everyone's centre is the first broadcaster's z.
        assert!((math::centre(&x, &f) - z1).norm() < 1e-12);
    }
}

/// Section 4.1, first simulation: 50 robots, random start, ε = 0.2, q in [0.1, 0.8],
/// α in [-0.2, 0.2], a circle. Exact slots and periods to a relative error of 1e-3 and 1e-6.
#[test]
fn paper_fifty_robot_circle() {
    let n = 50;
    let mut rng = Rng::new(2008);
    let f = formation_f64(Shape::Circle, n, 1.0);
    let mut k = Vec::new();
    let mut x: Vec<V> = random_team(&mut rng, n, 50.0)
        .into_iter()
        .map(|p| {
            let op = Operator::new_checked(rng.uniform_in(-0.2, 0.2)).unwrap();
            let ki = op.factor(rng.uniform_in(0.1, 0.8)).unwrap().value() as f64;
            k.push(ki);
            p * ki
        })
        .collect();
    let d0 = math::disagreement(&x, &f);
    let mut first = [None; 2];
    for t in 1..=(50 * n as u64) {
        math::slot(&mut x, &f, math::broadcaster(t, n), 0.2).unwrap();
        let e = math::disagreement(&x, &f) / d0;
        for (slot, tol) in first.iter_mut().zip([1e-3, 1e-6]) {
            if slot.is_none() && e <= tol {
                *slot = Some(t);
            }
        }
    }
    let e_final = math::disagreement(&x, &f) / d0;
    println!(
        "50-robot circle: D_0 = {d0:.3} m; rel. error 1e-3 after {:?} slots, 1e-6 after {:?} \
         slots; after the paper's 50 periods (2500 slots): {e_final:e}",
        first[0], first[1]
    );
    // |1 - ε|^t ≤ 1e-3  ⇔  t ≥ ln(1e-3)/ln(0.8) = 30.96: slot 31, inside the first period.
    assert_eq!(first[0], Some(31));
    assert_eq!(first[1], Some(62));
    // 0.8^2500 is 1e-242: what is left is the f64 rounding floor.
    assert!(e_final < 1e-12);
    // Physically each robot's estimate converges to k_i⁻¹ (c + f_i).
    let c = math::centre(&x, &f);
    for i in 0..n {
        let physical = x[i] / k[i];
        assert!((physical - (c + f[i]) / k[i]).norm() < 1e-9);
    }
}

fn lossy_run(n: usize, eps: f64, loss: f32, seed: u64, cap: u64) -> Option<u64> {
    let mut rng = Rng::new(seed);
    let f = formation_f64(Shape::Circle, n, 1.0);
    let mut x = random_team(&mut rng, n, 10.0);
    let d0 = math::disagreement(&x, &f);
    for t in 1..=cap {
        math::slot_lossy(&mut x, &f, math::broadcaster(t, n), eps, |_| {
            rng.uniform() >= loss
        })
        .unwrap();
        if math::disagreement(&x, &f) <= 1e-3 * d0 {
            return Some(t);
        }
    }
    None
}

#[test]
fn converges_with_twenty_and_fifty_percent_loss() {
    for loss in [0.2f32, 0.5] {
        for n in [4usize, 8, 50] {
            let runs: Vec<u64> = (0..10)
                .map(|s| lossy_run(n, 0.2, loss, 100 + s, 20_000).expect("no convergence"))
                .collect();
            let worst = *runs.iter().max().unwrap();
            println!("loss {loss}, N = {n}, ε = 0.2: slots to 1e-3 = {runs:?}");
            // Lossless is 31 slots; a receiver that misses with probability p updates at rate
            // (1-p): expect about 31/(1-p) slots, far below this cap.
            assert!(
                worst < (31.0 / (1.0 - loss as f64) * 4.0) as u64,
                "{runs:?}"
            );
        }
    }
}

#[test]
fn a_robot_that_dies_mid_run_is_dropped_and_the_rest_converge() {
    let n = 8;
    let mut rng = Rng::new(7);
    let f = formation_f64(Shape::Rectangle, n, 1.0);
    let mut x = random_team(&mut rng, n, 10.0);
    let dead = 3;
    let mut schedule: Vec<usize> = (0..n).collect();
    let mut t = 0u64;
    for _ in 0..2 * n {
        t += 1;
        let r = schedule[(t as usize - 1) % schedule.len()];
        math::slot(&mut x, &f, r, 0.3).unwrap();
    }
    // Robot 3 dies: it neither broadcasts nor updates; after K silent slots it leaves the
    // schedule (here at once: the model has no K).
    schedule.retain(|&i| i != dead);
    let frozen = x[dead];
    let live: Vec<usize> = schedule.clone();
    let d_live = |x: &[V]| {
        let xs: Vec<V> = live.iter().map(|&i| x[i]).collect();
        let fs: Vec<V> = live.iter().map(|&i| f[i]).collect();
        math::disagreement(&xs, &fs)
    };
    let d_before = d_live(&x);
    for k in 0..60u64 {
        let r = schedule[k as usize % schedule.len()];
        math::slot_lossy(&mut x, &f, r, 0.3, |i| i != dead).unwrap();
    }
    assert_eq!(x[dead], frozen);
    // The survivors still shrink by exactly 0.7 per slot among themselves.
    let want = 0.7f64.powi(60) * d_before;
    assert!(
        (d_live(&x) - want).abs() < 1e-9 * d_before,
        "{} vs {want}",
        d_live(&x)
    );
}

#[test]
fn travel_stays_within_the_analytic_bound() {
    // D_{t+1} ≤ |1-ε| D_t + d for route steps ≤ d taken by the independents only.
    for &eps in &[0.2f64, 0.5, 1.0, 1.5] {
        let n = 4;
        let f = formation_f64(Shape::Diamond, n, 1.0);
        let mut rng = Rng::new(eps.to_bits());
        let mut x = random_team(&mut rng, n, 5.0);
        let d = 0.05; // v_r T_s = 0.1 m/s · 0.5 s
        let d0 = math::disagreement(&x, &f);
        let rate = (1.0 - eps).abs();
        let mut bound = d0;
        let heading = V::new(0.6, 0.8);
        for t in 1..=600u64 {
            let r = math::broadcaster(t, n);
            math::slot(&mut x, &f, r, eps).unwrap();
            // Robots 0 and 1 are independent and move d along the route (not in their slot).
            math::drift(&mut x, heading * d, |i| i < 2 && i != r);
            bound = rate * bound + d;
            let dt = math::disagreement(&x, &f);
            assert!(dt <= bound + 1e-12, "eps={eps} t={t}: {dt} > {bound}");
            assert!(dt <= d0.max(d / (1.0 - rate)) + 1e-12);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Eqs. 18-20: with Z_t = X_t - f (eq. 18), Z_t = Π (I + εL_r(i)) Z_0 (eq. 19), so
    /// X_t - f = A_t (X_0 - f) (eq. 20). `math::apply_product_form` applied to Z_0 with the
    /// product of any schedule of broadcasters is the slot-by-slot iteration of eq. 16.
    #[test]
    fn eqs_18_to_20_the_product_applied_to_z0_is_the_iteration(
        n in 2usize..12, eps in 0.01f64..1.99, seed in any::<u64>(),
        schedule in proptest::collection::vec(0usize..12, 1..40),
    ) {
        let mut rng = Rng::new(seed);
        let f = formation_f64(Shape::Circle, n, 1.0);
        let x0 = random_team(&mut rng, n, 10.0);
        let schedule: Vec<usize> = schedule.into_iter().map(|r| r % n).collect();
        let mut x = x0.clone();
        for &r in &schedule {
            math::slot(&mut x, &f, r, eps).unwrap();
        }
        let mut z: Vec<V> = x0.iter().zip(&f).map(|(a, b)| a - b).collect();
        let mut v = vec![0.0; n];
        let a = math::product_form(eps, schedule.iter().copied(), &mut v);
        math::apply_product_form(a, &v, &mut z).unwrap();
        let scale = 1.0 + math::disagreement(&x0, &f);
        for i in 0..n {
            let want = x[i] - f[i];
            prop_assert!((z[i] - want).norm() <= 1e-9 * scale, "i={}: {:?} vs {:?}", i, z[i], want);
        }
        prop_assert_eq!(
            math::apply_product_form(a, &v[1..], &mut z),
            Err(math::MathError::LengthMismatch)
        );
    }

    /// Definition 3: the team is in formation f exactly when X - 1 ⊗ c = f for some c, that is
    /// when the formation error D vanishes; anywhere the formation is placed, D = 0, and moving
    /// one robot off its place by d makes D = |d|.
    #[test]
    fn definition_3_in_formation_exactly_when_the_error_vanishes(
        n in 2usize..16, cx in -50.0f64..50.0, cy in -50.0f64..50.0,
        shape in prop::sample::select(Shape::NAMED.to_vec()),
        who in 0usize..16, dx in -3.0f64..3.0, dy in -3.0f64..3.0,
    ) {
        let f = formation_f64(shape, n, 1.0);
        // The formation's places are distinct (f_i ≠ f_j).
        for i in 0..n {
            for j in i + 1..n {
                prop_assert!((f[i] - f[j]).norm() > 1e-6, "{:?}: f_{} = f_{}", shape, i, j);
            }
        }
        let c = V::new(cx, cy);
        let mut x: Vec<V> = f.iter().map(|fi| fi + c).collect();
        prop_assert!(math::disagreement(&x, &f) < 1e-9);
        prop_assert!((math::centre(&x, &f) - c).norm() < 1e-9);
        let d = V::new(dx, dy);
        x[who % n] += d;
        prop_assert!((math::disagreement(&x, &f) - d.norm()).abs() < 1e-9);
    }

    /// Definition 4: one period is every robot adjusting once, broadcasters r(1), ..., r(N) of
    /// eq. 17 in turn: `math::period` is those N slots, and its product form is
    /// A_N = (1 - ε)^N I + 1 v_Nᵀ.
    #[test]
    fn definition_4_a_period_is_each_robot_broadcasting_once_in_turn(
        n in 1usize..12, eps in 0.01f64..1.99, seed in any::<u64>(), periods in 1u64..4,
    ) {
        let mut rng = Rng::new(seed);
        let f = formation_f64(Shape::Grid, n, 1.5);
        let x0 = random_team(&mut rng, n, 10.0);
        let (mut by_period, mut by_slot) = (x0.clone(), x0.clone());
        for _ in 0..periods {
            math::period(&mut by_period, &f, eps).unwrap();
        }
        let slots = periods * n as u64;
        for t in 1..=slots {
            math::slot(&mut by_slot, &f, math::broadcaster(t, n), eps).unwrap();
        }
        let mut z: Vec<V> = x0.iter().zip(&f).map(|(a, b)| a - b).collect();
        let mut v = vec![0.0; n];
        let a = math::product_form(eps, (0..periods).flat_map(|_| 0..n), &mut v);
        prop_assert!((a - (1.0 - eps).powi(slots as i32)).abs() < 1e-12);
        math::apply_product_form(a, &v, &mut z).unwrap();
        for i in 0..n {
            prop_assert!((by_period[i] - by_slot[i]).norm() < 1e-12, "i={}", i);
            let err = (by_period[i] - f[i] - z[i]).norm();
            prop_assert!(err < 1e-9 * (1.0 + z[i].norm()), "i={}: {}", i, err);
        }
        prop_assert_eq!(
            math::period(&mut by_period, &f[1..], eps),
            Err(math::MathError::LengthMismatch)
        );
    }
}
