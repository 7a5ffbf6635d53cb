//! The chip the binaries run on: its start-up, the line the one-line JSON report goes out on,
//! and how a run ends. One of two, chosen by cargo feature:
//!
//! - without features, QEMU's **mps2-an386** (a Cortex-M4F FPGA image): no clocks to set,
//!   semihosting for the report and the exit status;
//! - with `stm32f405`, the **STM32F405** (the Crazyflie 2.x's MCU; QEMU `netduinoplus2`): clocks
//!   set up by `stm32f4xx-hal` (168 MHz from the 8 MHz crystal), the report on USART2 (the
//!   Crazyflie's expansion-deck UART2, PA2), no semihosting at all, as on a board without a
//!   debugger.
//!
//! Either way the robot's devices are the ports of `crate::board`: neither QEMU machine models
//! a radio, a camera, encoders or motors (see README.md, "The STM32F405 image").

#[cfg(not(feature = "stm32f405"))]
mod mps2;
#[cfg(not(feature = "stm32f405"))]
pub use mps2::{BOARD, exit, init, write};
#[cfg(not(feature = "stm32f405"))]
pub mod vectors;

#[cfg(feature = "stm32f405")]
mod stm32f405;
#[cfg(feature = "stm32f405")]
pub use stm32f405::{BOARD, exit, init, write};

/// What the chip's start-up did.
#[derive(Debug, Clone, Copy, Default)]
pub struct Boot {
    /// The core clock the start-up configured, Hz (what the clock tree was set to; QEMU runs
    /// its model at its own rate whatever the registers say).
    pub sysclk_hz: u32,
    /// Whether the chip's clock tree answered and was configured (`false` on the mps2-an386,
    /// which has none to set, and on a model that leaves the RCC out).
    pub clocks_configured: bool,
}
