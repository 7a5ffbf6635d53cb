//! Measuring on target: instructions by SysTick under QEMU's `-icount`, stack by painting.
//!
//! Under `-icount shift=0` QEMU gives every guest instruction exactly 1 ns of virtual time, and
//! SysTick counts virtual time at the board's CPU clock, so a SysTick delta is an instruction
//! count times a constant. [`calibrate`] measures that constant with a loop of known length, so
//! nothing here assumes the board's clock. Counts are repeatable for the same binary: they do
//! not depend on the host's load.

use core::arch::asm;
use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;

const RELOAD: u32 = 0x00ff_ffff;

/// Starts SysTick free-running from the processor clock.
pub fn start_counter(syst: &mut SYST) {
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(RELOAD);
    syst.clear_current();
    syst.enable_counter();
}

fn now() -> u32 {
    SYST::get_current()
}

fn elapsed(start: u32, end: u32) -> u32 {
    // SysTick counts down and wraps at 2^24.
    start.wrapping_sub(end) & RELOAD
}

/// Runs a loop of exactly `2 n` instructions (`subs`, `bne`).
#[inline(never)]
fn known_loop(n: u32) {
    if n == 0 {
        return;
    }
    // SAFETY: a register-only countdown loop; touches no memory.
    #[allow(unsafe_code)]
    unsafe {
        asm!("1:", "subs {0}, #1", "bne 1b", inout(reg) n => _, options(nomem, nostack));
    }
}

/// Instructions per SysTick tick, times 1000 (so that a fractional rate survives integer maths).
pub fn calibrate() -> u32 {
    const N: u32 = 1_000_000;
    let t0 = now();
    known_loop(N);
    let t1 = now();
    let ticks = elapsed(t0, t1).max(1);
    ((2 * N as u64 * 1000) / ticks as u64) as u32
}

/// The instructions one call of `f` takes, averaged over `calls` calls, given the calibration.
pub fn instructions<F: FnMut()>(per_tick_milli: u32, calls: u32, mut f: F) -> u32 {
    let t0 = now();
    for _ in 0..calls {
        f();
    }
    let t1 = now();
    let ticks = elapsed(t0, t1) as u64;
    (ticks * per_tick_milli as u64 / 1000 / calls.max(1) as u64) as u32
}

/// A calibrated instruction counter.
#[derive(Debug, Clone, Copy)]
pub struct Counter {
    per_tick_milli: u32,
    overhead: u32,
}

impl Counter {
    /// Starts SysTick, calibrates it, and measures the cost of a reading (subtracted from every
    /// count).
    pub fn new(syst: &mut SYST) -> Self {
        start_counter(syst);
        let per_tick_milli = calibrate();
        let mut c = Self {
            per_tick_milli,
            overhead: 0,
        };
        let mut least = u32::MAX;
        for _ in 0..8 {
            least = least.min(c.count(|| ()).0);
        }
        c.overhead = least;
        c
    }

    /// Instructions per SysTick tick, times 1000.
    pub fn per_tick_milli(&self) -> u32 {
        self.per_tick_milli
    }

    /// The instructions one call of `f` takes (resolution: one tick, 40 instructions on the
    /// mps2-an386), and what it returned.
    #[inline(never)]
    pub fn count<R>(&self, f: impl FnOnce() -> R) -> (u32, R) {
        let t0 = now();
        let r = core::hint::black_box(f());
        let t1 = now();
        let n = (elapsed(t0, t1) as u64 * self.per_tick_milli as u64 / 1000) as u32;
        (n.saturating_sub(self.overhead), r)
    }

    /// The mean instructions of `calls` calls of `f`.
    pub fn mean(&self, calls: u32, f: impl FnMut()) -> u32 {
        instructions(self.per_tick_milli, calls, f)
    }
}

unsafe extern "C" {
    static mut __sheap: u32;
    static _stack_start: u32;
}

const PAINT: u32 = 0x5a5a_a5a5;

/// Paints the unused stack, from the end of static RAM up to just below the current stack pointer.
#[inline(never)]
pub fn paint_stack() {
    let sp = cortex_m::register::msp::read() as usize;
    // SAFETY: the words between the end of .bss (`__sheap`) and 256 bytes below the live stack
    // pointer are unused: no heap exists, and the stack has not grown there yet.
    #[allow(unsafe_code)]
    unsafe {
        let mut p = core::ptr::addr_of_mut!(__sheap);
        while (p as usize) < sp - 256 {
            p.write_volatile(PAINT);
            p = p.add(1);
        }
    }
}

/// The deepest the stack has reached since [`paint_stack`], in bytes.
pub fn peak_stack() -> u32 {
    // SAFETY: reads words of RAM between the end of .bss and the stack top, all mapped.
    #[allow(unsafe_code)]
    unsafe {
        let top = core::ptr::addr_of!(_stack_start) as usize;
        let mut p = core::ptr::addr_of!(__sheap);
        while (p as usize) < top && p.read_volatile() == PAINT {
            p = p.add(1);
        }
        (top - p as usize) as u32
    }
}

/// How deep the stack is now, in bytes below its top.
#[inline(always)]
pub fn stack_depth() -> u32 {
    let sp = cortex_m::register::msp::read() as usize;
    (core::ptr::addr_of!(_stack_start) as usize).saturating_sub(sp) as u32
}

/// Static RAM in use: `.data` + `.bss`, from the linker's symbols.
pub fn static_ram() -> u32 {
    unsafe extern "C" {
        static __sdata: u32;
        static __sheap: u32;
    }
    // Taking the addresses of linker symbols, never reading them, is safe.
    (core::ptr::addr_of!(__sheap) as usize - core::ptr::addr_of!(__sdata) as usize) as u32
}

/// Marks the start of a window for `tools/profile.py --window` (a call it sees in QEMU's log).
#[inline(never)]
pub fn profile_start() {
    core::hint::black_box(0x5747_u32);
}

/// Marks the end of a profile window.
#[inline(never)]
pub fn profile_stop() {
    core::hint::black_box(0x5709_u32);
}
