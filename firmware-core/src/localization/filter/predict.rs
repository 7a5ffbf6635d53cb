//! The motion update (eq. 2): every particle moved by the odometry, with noise.

use super::heading_sums::HeadingSums;
use super::{MAX_STEP_M, MAX_STEP_RAD, ParticleFilter, PredictError};
use crate::fastmath;
use crate::sensors::OdometryDelta;

impl<const N: usize> ParticleFilter<N> {
    /// Motion update (eq. 2): moves every particle by `odometry`, given in the robot's frame at
    /// the previous reading, with noise drawn from [`FilterConfig::motion`].
    ///
    /// Cost per particle: three draws of one PRNG word each, a body-to-world rotation and a
    /// polynomial sine/cosine of the new heading (no libm call). Zero motion adds no noise and
    /// leaves the particles untouched.
    ///
    /// # Errors
    /// [`PredictError`] for non-finite or implausibly large steps.
    ///
    /// [`FilterConfig::motion`]: crate::localization::FilterConfig::motion
    pub fn predict(&mut self, odometry: &OdometryDelta) -> Result<(), PredictError> {
        if !odometry.is_finite() {
            return Err(PredictError::NonFinite);
        }
        let t2 = odometry.dx * odometry.dx + odometry.dy * odometry.dy;
        if t2 > MAX_STEP_M * MAX_STEP_M || odometry.dtheta.abs() > MAX_STEP_RAD {
            return Err(PredictError::TooLarge);
        }
        if t2 == 0.0 && odometry.dtheta == 0.0 {
            return Ok(());
        }
        // The step as the learned odometry factors correct it.
        let calibrated = self.config.calibration.is_on();
        let step = if calibrated {
            self.calibration.apply(odometry)
        } else {
            *odometry
        };
        let (dx, dy, dtheta) = (step.dx, step.dy, step.dtheta);
        let t2 = dx * dx + dy * dy;
        self.last_geometry = None;
        let t = fastmath::sqrt(t2);
        let r2 = dtheta * dtheta;
        let m = &self.config.motion;
        let sigma_rot = fastmath::sqrt(
            m.rot_rot * r2 + m.rot_trans * t2 + m.rot_walk * t + m.turn_walk * dtheta.abs(),
        );
        let sigma_along = fastmath::sqrt(m.trans_trans * t2 + m.trans_rot * r2 + m.trans_walk * t);
        let sigma_across =
            fastmath::sqrt(m.strafe_trans * t2 + m.trans_rot * r2 + m.trans_walk * t);
        // Unit vector of the step in the body frame; +x when turning in place.
        let (ux, uy) = if t > 1e-9 {
            (dx / t, dy / t)
        } else {
            (1.0, 0.0)
        };
        // The along/across noise, expressed in the body frame.
        let (ax, ay) = (ux * sigma_along, uy * sigma_along);
        let (cx, cy) = (-uy * sigma_across, ux * sigma_across);
        // The generator in a local, so that its state stays in registers through the loop.
        let mut rng = self.rng.clone();
        let mut sums = HeadingSums::ZERO;
        for p in self.particles.iter_mut() {
            let n_along = fastmath::normal(&mut rng);
            let n_across = fastmath::normal(&mut rng);
            let n_rot = fastmath::normal(&mut rng);
            let bx = dx + ax * n_along + cx * n_across;
            let by = dy + ay * n_along + cy * n_across;
            p.x += p.cos * bx - p.sin * by;
            p.y += p.sin * bx + p.cos * by;
            let (theta, (s, c)) =
                fastmath::wrap_sin_cos_inline(p.theta + dtheta + sigma_rot * n_rot);
            p.theta = theta;
            p.sin = s;
            p.cos = c;
            sums.add(p);
        }
        self.rng = rng;
        self.heading_sums = Some(sums);
        if calibrated {
            let noise = [
                sigma_along * sigma_along,
                sigma_across * sigma_across,
                sigma_rot * sigma_rot,
            ];
            self.calibration
                .accumulate(odometry, &step, noise, (ux, uy));
        }
        Ok(())
    }
}
