//! The STM32F405 (the Crazyflie 2.x's MCU; QEMU `netduinoplus2`): clocks from the HAL, the report
//! on USART2, and no semihosting (a board without a debugger would hard-fault on it).

use super::Boot;
use core::cell::RefCell;
use cortex_m::interrupt::Mutex;
use stm32f4xx_hal::pac;
use stm32f4xx_hal::prelude::*;
use stm32f4xx_hal::rcc::Config;
use stm32f4xx_hal::serial::Tx;

/// The board's name in reports.
pub const BOARD: &str = "stm32f405";

/// The Crazyflie 2.x's crystal (HSE).
const HSE_HZ: u32 = 8_000_000;
/// The part's top core clock, from the PLL (which also gives USB its 48 MHz).
const SYSCLK_HZ: u32 = 168_000_000;
/// The report's baud rate.
const BAUD: u32 = 115_200;

/// The report's UART, once [`init`] has set it up.
static TX: Mutex<RefCell<Option<Tx<pac::USART2>>>> = Mutex::new(RefCell::new(None));

/// Sets up the clocks and the report's UART (USART2 on PA2, the Crazyflie's deck UART2).
///
/// Every STM32F4 starts on its 16 MHz internal oscillator, and its RCC says so (`HSIRDY` set).
/// An RCC that does not answer has no clock tree to program, and the HAL's `freeze` would wait
/// for ever for the crystal and the PLL to report ready: then the chip stays on the reset clock,
/// and [`Boot::clocks_configured`] says so. (QEMU 7.2's `netduinoplus2` leaves the RCC out: it
/// reads as zero. It runs its model at 168 MHz whatever the registers say.)
pub fn init() -> Boot {
    let Some(dp) = pac::Peripherals::take() else {
        return Boot::default();
    };
    let clocks_configured = dp.RCC.cr().read().hsirdy().bit_is_set();
    let config = if clocks_configured {
        Config::hse(HSE_HZ.Hz())
            .sysclk(SYSCLK_HZ.Hz())
            .require_pll48clk()
    } else {
        Config::hsi()
    };
    let mut rcc = dp.RCC.freeze(config);
    let gpioa = dp.GPIOA.split(&mut rcc);
    if let Ok(tx) = dp.USART2.tx(gpioa.pa2, BAUD.bps(), &mut rcc) {
        cortex_m::interrupt::free(|cs| *TX.borrow(cs).borrow_mut() = Some(tx));
    }
    Boot {
        sysclk_hz: rcc.clocks.sysclk().raw(),
        clocks_configured,
    }
}

/// Writes a report line on the UART, waiting for it to go out.
pub fn write(bytes: &[u8]) {
    cortex_m::interrupt::free(|cs| {
        let mut tx = TX.borrow(cs).borrow_mut();
        let Some(tx) = tx.as_mut() else {
            return;
        };
        let mut rest = bytes;
        while !rest.is_empty() {
            // `Ok(0)` while the transmit register is full: wait.
            match embedded_io::Write::write(tx, rest) {
                Ok(n) => rest = &rest[n..],
                Err(_) => return,
            }
        }
        let _ = embedded_io::Write::flush(tx);
    });
}

/// Ends the run: there is no debugger to tell, so the report line is the result. The core
/// waits for ever (under QEMU the host ends the run once it has read the report).
pub fn exit(_pass: bool) -> ! {
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    write(b"{\"pass\":false,\"panic\":true}\n");
    exit(false)
}
