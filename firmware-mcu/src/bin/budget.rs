//! Budgets measured on target: instructions per call of each hot path, and stack.
//! Prints one JSON line over semihosting and exits 0; `run.sh` adds the ELF sizes and compares
//! with `expected/budget.json`.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use firmware_mcu::measure;
use panic_semihosting as _;
use protocol::*;

#[entry]
fn main() -> ! {
    measure::paint_stack();
    let mut cp = cortex_m::Peripherals::take().expect("taken once");
    measure::start_counter(&mut cp.SYST);
    let k = measure::calibrate();

    let key = TeamKey(*b"hetform team key");
    let mut tx = Link::<8>::new(&key, RobotId(1), 0);
    let mut rx = Link::<8>::new(&key, RobotId(2), 0);
    let pose = Message::Pose(PoseBroadcast {
        slot: Slot(1234),
        x: Coord::from_code(-12_345).unwrap_or(Coord::ZERO),
        y: Coord::from_code(6_789).unwrap_or(Coord::ZERO),
        theta: Angle::from_code(-1500).unwrap_or(Angle::ZERO),
        validity: Validity::from_code(200),
        alpha: Alpha::from_code(-40).unwrap_or(Alpha::ZERO),
        uncertainty: PoseUncertainty::UNKNOWN,
    });
    let mut wire = [0u8; MAX_FRAME_LEN];
    let mut frames = [[0u8; MAX_FRAME_LEN]; 16];
    let mut lens = [0usize; 16];
    let calls = 16u32;
    let mut i = 0usize;
    let encode = measure::instructions(k, calls, || {
        let f = tx.encode(core::hint::black_box(&pose), &mut wire).map(|w| w.len()).unwrap_or(0);
        frames[i % 16][..f].copy_from_slice(&wire[..f]);
        lens[i % 16] = f;
        i += 1;
    });
    let mut j = 0usize;
    let mut accepted = 0u32;
    let decode = measure::instructions(k, calls, || {
        if rx.accept(core::hint::black_box(&frames[j % 16][..lens[j % 16]])).is_ok() {
            accepted += 1;
        }
        j += 1;
    });
    if accepted != calls {
        hprintln!("{{\"error\":\"only {} of {} frames verified\"}}", accepted, calls);
        debug::exit(debug::EXIT_FAILURE);
    }
    let stack = measure::peak_stack();
    hprintln!(
        "{{\"instructions_per_tick_milli\":{},\"pose_encode_authenticate\":{},\"pose_verify_decode\":{},\"peak_stack_bytes\":{},\"static_ram_bytes\":{}}}",
        k,
        encode,
        decode,
        stack,
        measure::static_ram()
    );
    debug::exit(debug::EXIT_SUCCESS);
    loop {}
}
