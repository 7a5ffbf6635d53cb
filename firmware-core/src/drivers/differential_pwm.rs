//! A differential drive on two H-bridges: a PWM channel sets each wheel's speed, a pin its direction.

use embedded_hal::digital::OutputPin;
use embedded_hal::pwm::SetDutyCycle;

/// A PWM or direction-pin error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriveError<P, D> {
    /// The PWM channel failed.
    Pwm(P),
    /// The direction pin failed.
    Pin(D),
    /// A legged body's command sent to a wheeled drive: the drive stops instead.
    WrongBody,
}

impl<P: core::fmt::Debug, D: core::fmt::Debug> core::fmt::Display for DriveError<P, D> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DriveError::Pwm(e) => write!(f, "PWM error: {e:?}"),
            DriveError::Pin(e) => write!(f, "direction pin error: {e:?}"),
            DriveError::WrongBody => f.write_str("a legged command for a wheeled drive"),
        }
    }
}

impl<P: core::fmt::Debug, D: core::fmt::Debug> core::error::Error for DriveError<P, D> {}

/// Two wheels, each an H-bridge with a PWM speed input and a direction pin (high = forward).
///
/// Duty is proportional to wheel speed: `duty = |v| / max_wheel_speed · max_duty`, clamped, so no
/// input (NaN included, which stops the wheel) can drive a wheel beyond its maximum.
#[derive(Debug)]
pub struct PwmDifferentialDrive<PL, PR, DL, DR> {
    left_pwm: PL,
    right_pwm: PR,
    left_dir: DL,
    right_dir: DR,
    max_wheel_speed: f32,
}

impl<PL, PR, DL, DR, PE, DE> PwmDifferentialDrive<PL, PR, DL, DR>
where
    PL: SetDutyCycle<Error = PE>,
    PR: SetDutyCycle<Error = PE>,
    DL: OutputPin<Error = DE>,
    DR: OutputPin<Error = DE>,
{
    /// A drive whose wheels reach `max_wheel_speed` (m/s, > 0) at full duty.
    ///
    /// Returns `None` if `max_wheel_speed` is not a positive finite number.
    pub fn new(
        left_pwm: PL,
        right_pwm: PR,
        left_dir: DL,
        right_dir: DR,
        max_wheel_speed: f32,
    ) -> Option<Self> {
        (max_wheel_speed.is_finite() && max_wheel_speed > 0.0).then_some(Self {
            left_pwm,
            right_pwm,
            left_dir,
            right_dir,
            max_wheel_speed,
        })
    }

    /// Sets both wheels' speeds in m/s (positive forward).
    ///
    /// # Errors
    /// The first PWM or pin error; the other wheel may already have been set.
    pub fn set_wheel_speeds(&mut self, left: f32, right: f32) -> Result<(), DriveError<PE, DE>> {
        let max = self.max_wheel_speed;
        set_wheel(&mut self.left_pwm, &mut self.left_dir, left, max)?;
        set_wheel(&mut self.right_pwm, &mut self.right_dir, right, max)
    }

    /// Both wheels to zero duty.
    ///
    /// # Errors
    /// As [`Self::set_wheel_speeds`].
    pub fn stop(&mut self) -> Result<(), DriveError<PE, DE>> {
        self.set_wheel_speeds(0.0, 0.0)
    }

    /// The peripherals back.
    pub fn release(self) -> (PL, PR, DL, DR) {
        (self.left_pwm, self.right_pwm, self.left_dir, self.right_dir)
    }
}

fn set_wheel<P, D>(
    pwm: &mut P,
    dir: &mut D,
    speed: f32,
    max: f32,
) -> Result<(), DriveError<P::Error, D::Error>>
where
    P: SetDutyCycle,
    D: OutputPin,
{
    let speed = if speed.is_finite() { speed } else { 0.0 };
    if speed >= 0.0 {
        dir.set_high().map_err(DriveError::Pin)?;
    } else {
        dir.set_low().map_err(DriveError::Pin)?;
    }
    let max_duty = pwm.max_duty_cycle();
    let fraction = (f32::abs(speed) / max).min(1.0);
    let duty = crate::fastmath::round(fraction * max_duty as f32) as u16;
    pwm.set_duty_cycle(duty.min(max_duty))
        .map_err(DriveError::Pwm)
}

impl<PL, PR, DL, DR, PE, DE> crate::hal::Drive for PwmDifferentialDrive<PL, PR, DL, DR>
where
    PL: SetDutyCycle<Error = PE>,
    PR: SetDutyCycle<Error = PE>,
    DL: OutputPin<Error = DE>,
    DR: OutputPin<Error = DE>,
    PE: core::fmt::Debug,
    DE: core::fmt::Debug,
{
    type Error = DriveError<PE, DE>;

    fn command(&mut self, command: &crate::motion::BodyCommand) -> Result<(), Self::Error> {
        match *command {
            crate::motion::BodyCommand::Wheeled { left, right, .. } => {
                self.set_wheel_speeds(left, right)
            }
            crate::motion::BodyCommand::Legged { .. } => {
                self.stop()?;
                Err(DriveError::WrongBody)
            }
        }
    }
}
