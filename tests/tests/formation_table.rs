//! The closing-note figures, printed with `cargo test -p tests --test formation_table -- --nocapture`.
//!
//! **Convergence.** Relative error e_t = D_t / D_0, D = max over pairs |z_i - z_j|, z = x̄ - f
//! (zero exactly in formation, Definition 3). "Slots to converge" is the first slot t after
//! which e stays ≤ 1e-3 up to a cap of 20,000 slots; periods = ⌈slots / N⌉. Team-level model
//! (`formation::math`, f64), a circle of scale 1 m, start uniform in a 10 m square. With loss,
//! each receiver misses each broadcast independently with probability 0.2; median and maximum
//! over 25 seeds.
//!
//! **Assignment.** Eight robots in the rectangle switch to the diamond (Fig. 5), ε = 0.25 (the
//! paper's second simulation), with the paper's fixed indices (place i to place i, both in
//! reading order) against the protocol's least-squared-travel assignment: the static cost
//! Σ |f_old - f_new| and the path length actually driven (sum over slots and robots of
//! |x̄(t) - x̄(t-1)|) to 1e-6.

// Matrix-style index loops read as the equations do.
#![allow(clippy::needless_range_loop)]

use firmware_core::formation::{Formation, Hungarian, math};
use firmware_core::rng::Rng;
use nalgebra::Vector2;
use protocol::Shape;

type V = Vector2<f64>;

const CAP: u64 = 20_000;

fn offsets(shape: Shape, n: usize) -> Vec<V> {
    Formation::new(shape, n, 1.0)
        .unwrap()
        .offsets()
        .iter()
        .map(|f| V::new(f.x as f64, f.y as f64))
        .collect()
}

/// Slots until e stays ≤ 1e-3 (None: not by the cap).
fn slots_to_converge(n: usize, eps: f64, loss: f32, seed: u64) -> Option<u64> {
    let f = offsets(Shape::Circle, n);
    let mut rng = Rng::new(seed);
    let mut x: Vec<V> = (0..n)
        .map(|_| V::new(rng.uniform() as f64 * 10.0, rng.uniform() as f64 * 10.0))
        .collect();
    let d0 = math::disagreement(&x, &f);
    let mut last_above = 0;
    for t in 1..=CAP {
        math::slot_lossy(&mut x, &f, math::broadcaster(t, n), eps, |_| {
            loss == 0.0 || rng.uniform() >= loss
        })
        .unwrap();
        let e = math::disagreement(&x, &f) / d0;
        if e.is_nan() || e > 1e-3 {
            last_above = t;
        }
        // Far below, and (for ε ≤ 1, or without loss) D never grows again: stop early.
        if e < 1e-9 || !e.is_finite() || e > 1e12 {
            break;
        }
    }
    (last_above < CAP).then_some(last_above + 1)
}

fn fmt(s: Option<u64>, n: usize) -> String {
    match s {
        Some(s) => format!("{s} ({})", s.div_ceil(n as u64)),
        None => "no".into(),
    }
}

#[test]
fn convergence_table() {
    let epsilons = [0.1f64, 0.2, 0.5, 1.0, 1.5, 1.9];
    let sizes = [4usize, 8, 50];
    println!("\nslots (periods) to relative error 1e-3; 20 % loss: median / max of 25 seeds\n");
    println!("| ε | N | no loss | 20 % loss, median | 20 % loss, max |");
    println!("|---|---|---|---|---|");
    for &eps in &epsilons {
        let exact = if eps == 1.0 {
            1
        } else {
            ((1e-3f64).ln() / (1.0 - eps).abs().ln()).ceil() as u64
        };
        for &n in &sizes {
            let clean = slots_to_converge(n, eps, 0.0, 1);
            // Without loss, D_t = |1-ε|^t D_0 exactly: the count is the closed form, for any N.
            assert_eq!(clean, Some(exact), "eps {eps} N {n}");
            let mut lossy: Vec<Option<u64>> = (0..25)
                .map(|s| slots_to_converge(n, eps, 0.2, 1000 + s))
                .collect();
            lossy.sort_by_key(|s| s.unwrap_or(u64::MAX));
            let median = lossy[12];
            let max = lossy[24];
            println!(
                "| {eps} | {n} | {} | {} | {} |",
                fmt(clean, n),
                fmt(median, n),
                fmt(max, n)
            );
            if eps <= 1.0 {
                // Stochastic factors, convex combinations: always converges.
                assert!(max.is_some(), "eps {eps} N {n}");
            }
        }
    }
}

fn travel(assign: &[usize], eps: f64) -> (f64, f64) {
    let rect = offsets(Shape::Rectangle, 8);
    let dia = offsets(Shape::Diamond, 8);
    // In the rectangle, centred at (5, 5); then the diamond's offsets, place assign[i] for i.
    let mut x: Vec<V> = rect.iter().map(|f| f + V::new(5.0, 5.0)).collect();
    let f: Vec<V> = (0..8).map(|i| dia[assign[i]]).collect();
    let statics: f64 = (0..8).map(|i| (rect[i] - f[i]).norm()).sum();
    let d0 = math::disagreement(&x, &f);
    let mut path = 0.0;
    for t in 1..=10_000 {
        let before = x.clone();
        math::slot(&mut x, &f, math::broadcaster(t, 8), eps).unwrap();
        path += x
            .iter()
            .zip(&before)
            .map(|(a, b)| (a - b).norm())
            .sum::<f64>();
        if math::disagreement(&x, &f) <= 1e-6 * d0 {
            break;
        }
    }
    (statics, path)
}

#[test]
fn rectangle_to_diamond_assignment_saving() {
    let rect = Formation::new(Shape::Rectangle, 8, 1.0).unwrap();
    let dia = Formation::new(Shape::Diamond, 8, 1.0).unwrap();
    let mut h = Hungarian::new();
    let mut out = [None; 8];
    let total = h
        .solve(
            8,
            8,
            |i, j| (rect.offsets()[i] - dia.offsets()[j]).norm_squared(),
            &mut out,
        )
        .unwrap();
    let best: Vec<usize> = out.iter().map(|o| o.unwrap()).collect();
    let fixed: Vec<usize> = (0..8).collect();
    let (s_fixed, p_fixed) = travel(&fixed, 0.25);
    let (s_best, p_best) = travel(&best, 0.25);
    println!("\nrectangle -> diamond, 8 robots, scale 1 m, eps 0.25");
    println!("| assignment | Σ|f_old - f_new| (m) | path driven to 1e-6 (m) |");
    println!("|---|---|---|");
    println!("| fixed indices (paper) | {s_fixed:.3} | {p_fixed:.3} |");
    println!("| least squared travel (Hungarian) {best:?} | {s_best:.3} | {p_best:.3} |");
    println!(
        "saving: {:.1} % static, {:.1} % driven",
        100.0 * (1.0 - s_best / s_fixed),
        100.0 * (1.0 - p_best / p_fixed)
    );
    let squared = |a: &[usize]| -> f64 {
        (0..8)
            .map(|i| (rect.offsets()[i] - dia.offsets()[a[i]]).norm_squared() as f64)
            .sum()
    };
    assert!((squared(&best) - total as f64).abs() < 1e-4);
    assert!(squared(&best) <= squared(&fixed) + 1e-6);
    assert!(s_best <= s_fixed + 1e-9);
    assert!(p_best < p_fixed);
}
