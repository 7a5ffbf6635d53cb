//! QEMU's mps2-an386: the core runs at the board's fixed 25 MHz; the report and the exit
//! status go to the host by semihosting.

use super::Boot;
use cortex_m_semihosting::{debug, hio};

/// The board's name in reports.
pub const BOARD: &str = "mps2-an386";

/// Nothing to set up: the FPGA image has a fixed clock.
pub fn init() -> Boot {
    Boot {
        sysclk_hz: 25_000_000,
        clocks_configured: false,
    }
}

/// Writes a report line to the host's stdout.
pub fn write(bytes: &[u8]) {
    if let Ok(mut out) = hio::hstdout() {
        let _ = out.write_all(bytes);
    }
}

/// Ends the QEMU run with this status (semihosting `SYS_EXIT`).
pub fn exit(pass: bool) -> ! {
    debug::exit(if pass {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    // Not reached under QEMU; a real board without a debugger would stop here.
    loop {
        cortex_m::asm::wfi();
    }
}
