//! The protocol's mathematics on a whole team, without timing, radios or robots: eq. 16 one slot
//! at a time, on `&mut [SVector<T, D>]`, generic over the scalar (f32 on the robot, f64 in tests)
//! and the dimension (2 for positions; the paper's n = 3 includes θ). Allocation-free; host-sim
//! and the tests run it directly.
//!
//! # The algebra, and the proof of Theorem 1
//!
//! Write z_i = x̄_i - f_i (eq. 18). In the slot of broadcaster r, eq. 16 is
//! z_i ← (1 - ε) z_i + ε z_r for every i ≠ r, and z_r unchanged: the factor of eq. 19 is
//! I + εL_r = (1 - ε) I + ε 1 e_rᵀ (⊗ I_n, which we leave out: coordinates never mix).
//!
//! 1. **Every pair shrinks by exactly |1 - ε|.** For i, j ≠ r,
//!    z_i - z_j ← (1 - ε)(z_i - z_j); for the broadcaster, z_i - z_r ← (1 - ε)(z_i - z_r).
//!    So *all* pairwise disagreements (not only those with the broadcaster) are multiplied by the
//!    same signed factor (1 - ε) in every slot, whatever r is and whatever α and q are (α only
//!    changes what x̄ is, not the dynamics of x̄). Hence, with D_t = max_ij |z_i - z_j|,
//!    D_t = |1 - ε|^t D_0 **exactly**, for every slot order.
//! 2. **Product structure.** Matrices of the form a I + 1 vᵀ are closed under multiplication,
//!    and each factor has row sums 1, so A_t = (1 - ε)^t I + 1 v_tᵀ with
//!    v_{t} = v_{t-1} + ε (1 - ε)^(t-1) e_{r(t)} ([`product_form`]). Therefore
//!    X_t - 1 ⊗ c_t = (1 - ε)^t (X_0 - f) + f with c_t = Σ_j v_t,j z_j(0).
//! 3. **Theorem 1, both ways.** If 0 < ε < 2 then |1 - ε| < 1, the series v_t converges
//!    absolutely, c = lim c_t = Σ_s ε (1 - ε)^s z_{r(s+1)}(0) exists, and
//!    X_t - 1 ⊗ c → f: the team converges to the formation (Definition 3), for any N, any α and
//!    any start. If ε ≤ 0 or ε ≥ 2 then |1 - ε| ≥ 1 and D_t ≥ D_0: unless the team starts in
//!    formation it never converges (ε = 0 and ε = 2 keep D_t = D_0, outside [0, 2] D_t grows
//!    geometrically).
//! 4. **ε = 1 is one slot**, not one period as the paper says: every robot jumps onto the first
//!    broadcaster's z, and D_1 = 0 (c = z_{r(1)}(0): leader-following, as the paper remarks).
//!    The rate |1 - ε| is symmetric about ε = 1: ε = 1.5 converges exactly as fast as ε = 0.5,
//!    and ε = 1.9 as slowly as ε = 0.1 (overshooting, the sign of every disagreement flips each
//!    slot). The paper's "with ε increasing there will be less periods" holds only on (0, 1].
//!
//! # Loss
//!
//! A robot that misses r's broadcast keeps its z ([`slot_lossy`]): its row of the factor is the
//! identity row. For ε in (0, 1] every factor is still a stochastic matrix (each new z_i is a
//! convex combination of old ones), so the convex hull of the z never grows and, as long as every
//! robot receives from every other with positive probability, the team still converges (more
//! slowly). For ε in (1, 2) a lossy slot can *grow* D: a receiver jumps past the broadcaster while
//! a non-receiver stays, so D can reach (1 + |1 - ε|) D. Convergence then is not guaranteed; the
//! tests and the closing table measure it.
//!
//! # Travel
//!
//! When some robots also move by d in a slot (the independent robots carrying the formation along
//! a route, [`drift`]), D_{t+1} ≤ |1 - ε| D_t + |d|, hence
//! D_t ≤ |1 - ε|^t D_0 + |d| (1 - |1 - ε|^t) / (1 - |1 - ε|) ≤ max(D_0, |d| / (1 - |1 - ε|)):
//! the formation error stays bounded while the team moves; see the `protocol` module for what
//! d is in time and speed.

use core::fmt;

use nalgebra::{RealField, SVector};

/// Why a team-level operation could not run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MathError {
    /// The state and the formation have different lengths.
    LengthMismatch,
    /// The broadcaster index is not a robot of the team.
    NoSuchRobot,
}

impl fmt::Display for MathError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::LengthMismatch => write!(f, "state and formation lengths differ"),
            Self::NoSuchRobot => write!(f, "broadcaster index out of range"),
        }
    }
}

impl core::error::Error for MathError {}

/// The broadcaster r(t) of slot `t` (t = 1, 2, ...; eq. 17), as a 0-based index for a team of
/// `n` robots: robot t mod N in turn. Slot 0 (the initial state) and n = 0 give 0.
pub const fn broadcaster(t: u64, n: usize) -> usize {
    if n == 0 || t == 0 {
        return 0;
    }
    ((t - 1) % n as u64) as usize
}

fn check<T, const D: usize>(
    x: &[SVector<T, D>],
    f: &[SVector<T, D>],
    r: usize,
) -> Result<(), MathError>
where
    T: RealField + Copy,
{
    if x.len() != f.len() {
        return Err(MathError::LengthMismatch);
    }
    if r >= x.len() {
        return Err(MathError::NoSuchRobot);
    }
    Ok(())
}

/// One slot of eq. 16: robot `r` holds still and broadcasts, every other robot i sets
/// x̄_i ← x̄_i + ε((x̄_r - f_r) - (x̄_i - f_i)). The paper writes the slots of the first period
/// out one by one: robot-wise, eq. 10 (r = 1), eq. 12 (r = 2) and eq. 14 (r = N); as the team's
/// state, X_t = (I + εL_r) X_{t-1} - εL_r f, eq. 11 (r = 1), eq. 13 (r = 2) and eq. 15 (r = N).
/// Checked against that matrix form in `tests/formation_math.rs`.
///
/// # Errors
/// [`MathError`] for mismatched lengths or `r` out of range; nothing is changed then.
pub fn slot<T, const D: usize>(
    x: &mut [SVector<T, D>],
    f: &[SVector<T, D>],
    r: usize,
    epsilon: T,
) -> Result<(), MathError>
where
    T: RealField + Copy,
{
    slot_lossy(x, f, r, epsilon, |_| true).map(|_| ())
}

/// One slot of eq. 16 over a lossy radio: only robots for which `delivered(i)` is true receive
/// r's broadcast and update; the others keep their x̄. Returns how many robots updated.
///
/// # Errors
/// [`MathError`] for mismatched lengths or `r` out of range; nothing is changed then.
pub fn slot_lossy<T, const D: usize>(
    x: &mut [SVector<T, D>],
    f: &[SVector<T, D>],
    r: usize,
    epsilon: T,
    mut delivered: impl FnMut(usize) -> bool,
) -> Result<usize, MathError>
where
    T: RealField + Copy,
{
    check(x, f, r)?;
    let zr = x[r] - f[r];
    let mut updated = 0;
    for (i, (xi, fi)) in x.iter_mut().zip(f.iter()).enumerate() {
        if i != r && delivered(i) {
            let zi = *xi - *fi;
            *xi += (zr - zi) * epsilon;
            updated += 1;
        }
    }
    Ok(updated)
}

/// One period (Definition 4): slots with broadcasters 0, 1, ..., N - 1 in turn (eq. 11, eq. 13,
/// ..., eq. 15 in sequence, the schedule r(t) of eq. 17).
///
/// # Errors
/// [`MathError::LengthMismatch`].
pub fn period<T, const D: usize>(
    x: &mut [SVector<T, D>],
    f: &[SVector<T, D>],
    epsilon: T,
) -> Result<(), MathError>
where
    T: RealField + Copy,
{
    if x.len() != f.len() {
        return Err(MathError::LengthMismatch);
    }
    for r in 0..x.len() {
        slot(x, f, r, epsilon)?;
    }
    Ok(())
}

/// Adds `d` to the x̄ of every robot for which `moves(i)` is true: the independent robots
/// carrying the formation along its route during one slot.
pub fn drift<T, const D: usize>(
    x: &mut [SVector<T, D>],
    d: SVector<T, D>,
    mut moves: impl FnMut(usize) -> bool,
) where
    T: RealField + Copy,
{
    for (i, xi) in x.iter_mut().enumerate() {
        if moves(i) {
            *xi += d;
        }
    }
}

/// The formation error D = max over pairs |z_i - z_j|, z = x̄ - f (eq. 18): zero exactly when the
/// team is in formation (Definition 3), independent of where the formation is. O(N²).
///
/// Mismatched lengths compare the common prefix.
pub fn disagreement<T, const D: usize>(x: &[SVector<T, D>], f: &[SVector<T, D>]) -> T
where
    T: RealField + Copy,
{
    let n = x.len().min(f.len());
    let mut worst = T::zero();
    for i in 0..n {
        let zi = x[i] - f[i];
        for j in i + 1..n {
            // Generic over the scalar: nalgebra's norm is the one that serves every T.
            #[allow(clippy::disallowed_methods)]
            let d = (zi - (x[j] - f[j])).norm();
            if d > worst {
                worst = d;
            }
        }
    }
    worst
}

/// The mean of z = x̄ - f (eq. 18; the formation's centre as the team currently sees it).
///
/// Returns zero for an empty team.
pub fn centre<T, const D: usize>(x: &[SVector<T, D>], f: &[SVector<T, D>]) -> SVector<T, D>
where
    T: RealField + Copy,
{
    let n = x.len().min(f.len());
    let mut sum = SVector::<T, D>::zeros();
    for i in 0..n {
        sum += x[i] - f[i];
    }
    if n == 0 {
        return sum;
    }
    let mut count = T::zero();
    for _ in 0..n {
        count += T::one();
    }
    sum / count
}

/// The product A_t = Π (I + εL_r(i)) of eq. 19 and eq. 21, in closed form (see the module doc):
/// for the broadcasters `schedule` (one per slot, in order), returns a = (1 - ε)^t and writes v
/// with A_t = a I + 1 vᵀ, so that z_t = a z_0 + 1 (vᵀ z_0). Broadcasters outside `v` are
/// skipped.
pub fn product_form<T>(epsilon: T, schedule: impl IntoIterator<Item = usize>, v: &mut [T]) -> T
where
    T: RealField + Copy,
{
    for w in v.iter_mut() {
        *w = T::zero();
    }
    let mut a = T::one();
    let keep = T::one() - epsilon;
    for r in schedule {
        // A_t = ((1-ε)I + ε 1 e_rᵀ)(a I + 1 vᵀ) and e_rᵀ(a I + 1 vᵀ) = a e_rᵀ + vᵀ, so
        // A_t = (1-ε) a I + 1 ((1-ε) v + ε a e_r + ε v)ᵀ = (1-ε) a I + 1 (v + ε a e_r)ᵀ.
        if let Some(vr) = v.get_mut(r) {
            *vr += epsilon * a;
        }
        a *= keep;
    }
    a
}

/// Applies the product form to a starting state z_0 = X_0 - f (eq. 18): the z of every robot
/// after the schedule, z_t,i = a z_0,i + Σ_j v_j z_0,j, that is X_t - f = A_t (X_0 - f) of
/// eq. 20 (add f for eq. 21). Writes into `z` in place.
///
/// # Errors
/// [`MathError::LengthMismatch`] if `v` and `z` differ in length.
pub fn apply_product_form<T, const D: usize>(
    a: T,
    v: &[T],
    z: &mut [SVector<T, D>],
) -> Result<(), MathError>
where
    T: RealField + Copy,
{
    if v.len() != z.len() {
        return Err(MathError::LengthMismatch);
    }
    let mut c = SVector::<T, D>::zeros();
    for (w, zj) in v.iter().zip(z.iter()) {
        c += *zj * *w;
    }
    for zi in z.iter_mut() {
        *zi = *zi * a + c;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn broadcaster_follows_eq_17() {
        // r(t) = t for 0 < t ≤ N, t - iN after: 1-based robots 1..N, here 0-based.
        let order: Vec<usize> = (1..=9).map(|t| broadcaster(t, 4)).collect();
        assert_eq!(order, [0, 1, 2, 3, 0, 1, 2, 3, 0]);
        assert_eq!(broadcaster(5, 0), 0);
    }

    #[test]
    fn errors_change_nothing() {
        let mut x = [Vector2::new(1.0f32, 2.0); 3];
        let f = [Vector2::zeros(); 2];
        assert_eq!(slot(&mut x, &f, 0, 0.5), Err(MathError::LengthMismatch));
        let f = [Vector2::zeros(); 3];
        assert_eq!(slot(&mut x, &f, 3, 0.5), Err(MathError::NoSuchRobot));
        assert_eq!(x, [Vector2::new(1.0, 2.0); 3]);
    }

    #[test]
    fn epsilon_one_is_one_slot_f32() {
        let f = [
            Vector2::new(1.0f32, 0.0),
            Vector2::new(0.0, 1.0),
            Vector2::new(-1.0, 0.0),
        ];
        let mut x = [
            Vector2::new(5.0f32, -3.0),
            Vector2::new(0.2, 7.0),
            Vector2::new(-9.0, 1.0),
        ];
        slot(&mut x, &f, 1, 1.0).unwrap();
        assert!(disagreement(&x, &f) < 1e-6);
        // Leader-following: the centre is the first broadcaster's z.
        let c = centre(&x, &f);
        assert!((c - Vector2::new(0.2, 6.0)).norm() < 1e-6);
    }
}
