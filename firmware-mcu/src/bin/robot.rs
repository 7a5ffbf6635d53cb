//! The single-robot firmware image, as it would ship: one `Controller<128>` driven by the HAL's
//! `Runner` over this board's devices. Its ELF gives the flash and static-RAM budget figures.
//!
//! The QEMU board has no sensors, so the devices are ports of the on-chip world (one body, the
//! arena's landmarks and posts, a camera and a laser) and three scripted teammates ([`Echo`])
//! that send authenticated pose broadcasts and heartbeats in their slots. The robot boots 1.5 m
//! from its place in the square, drives there, and after 30 s of simulated time reports its
//! localization and formation errors and its peak stack, then exits (on a real board the loop
//! runs forever). No `core::fmt` and a panic handler that only exits: the image carries the
//! firmware and as little else as possible.
#![no_std]
#![no_main]

use core::mem::MaybeUninit;
use cortex_m_rt::entry;
use firmware_core::controller::Outputs;
use firmware_core::geometry::Pose;
use firmware_core::time::Instant;
use firmware_mcu::board::PortRunner;
use firmware_mcu::report::{Json, exit};
use firmware_mcu::team::{self, Echo, PARTICLES, STEP, TEAM};
use firmware_mcu::world::{Eyes, World};
use firmware_mcu::{chip, measure, world};
use protocol::Role;

// (The STM32F405's chip module has its own, which reports on the UART.)
#[cfg(not(feature = "stm32f405"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    exit(false)
}

/// Simulated seconds before the report.
const RUN_S: i64 = 30;
/// A laser scan every this many control steps (5 Hz).
const SCAN_EVERY: i64 = 4;

/// Builds the Runner in static memory (.bss), in place, as on a real board; not inlined, so
/// that its temporaries leave the stack when it returns.
#[inline(never)]
fn boot(start: Pose) -> Option<&'static mut PortRunner<PARTICLES>> {
    let slot: &'static mut MaybeUninit<PortRunner<PARTICLES>> =
        cortex_m::singleton!(: MaybeUninit<PortRunner<PARTICLES>> = MaybeUninit::uninit())?;
    team::runner_in(slot, 0, Role::Independent, start)
}

/// One control step, not inlined into the simulation loop, so that its stack is measured apart
/// from the on-chip world's: the firmware's own stack need (a real board's loop only waits for
/// the next step besides).
#[inline(never)]
fn control_step(robot: &mut PortRunner<PARTICLES>, now: Instant) -> Outputs {
    robot.poll(now)
}

#[entry]
fn main() -> ! {
    // Clocks and the report line first: their stack is not the firmware's.
    let chip = chip::init();
    measure::paint_stack();
    let Some((start, places)) = team::scene() else {
        exit(false)
    };
    let mut echoes = [
        Echo::new(1, places[1]),
        Echo::new(2, places[2]),
        Echo::new(3, places[3]),
    ];
    let mut world = World::<TEAM>::new(
        [start, places[1], places[2], places[3]],
        [Eyes::Landmarks; TEAM],
        7,
    );
    // Boot's own stack, below this frame (which holds the on-chip world and the scripted
    // teammates: a real board's `main` has neither), as for the control step.
    let boot_depth = measure::stack_depth();
    let Some(robot) = boot(start) else {
        exit(false)
    };
    let boot_stack = measure::peak_stack().saturating_sub(boot_depth);
    // The control loop's own peak: paint again below the live frame.
    measure::paint_stack();

    let dt = STEP.secs_f32();
    let steps = RUN_S * 1_000_000 / STEP.micros();
    let mut worst_late_error = 0.0f32;
    let mut caller_depth = 0u32;
    for k in 0..steps {
        let now = Instant::from_micros(k * STEP.micros());
        let mut frames = heapless::Vec::new();
        for e in echoes.iter_mut() {
            e.poll(now, &mut frames);
        }
        world::deliver(robot, &frames);
        world.sense(0, robot, k % SCAN_EVERY == 0);
        caller_depth = caller_depth.max(measure::stack_depth());
        let out = control_step(robot, now);
        world.act(0, robot, dt);
        robot.radio.outbox.clear(); // the echoes do not listen
        if k >= steps - 100 {
            let e = (out.estimate.position() - world.truth[0].position()).norm();
            worst_late_error = worst_late_error.max(e);
        }
    }
    let truth = world.truth[0];
    let formation_error = (truth.position() - places[0].position()).norm();
    let c = robot.controller.stats();
    let pass = worst_late_error < 0.15 && formation_error < 0.2 && c.sightings_used > 0;
    Json::new()
        .boolean("pass", pass)
        .chip(&chip)
        .uint("robot_steps", steps as u64)
        .num("robot_localization_error_m", worst_late_error)
        .num("robot_formation_error_m", formation_error)
        .uint(
            "robot_frames_accepted",
            robot.controller.rx_stats().accepted as u64,
        )
        .uint("robot_boot_stack_bytes", boot_stack as u64)
        .uint("robot_peak_stack_bytes", measure::peak_stack() as u64)
        .uint(
            "robot_step_stack_bytes",
            measure::peak_stack().saturating_sub(caller_depth) as u64,
        )
        .uint("robot_static_ram_bytes", measure::static_ram() as u64)
        .print();
    exit(pass)
}
