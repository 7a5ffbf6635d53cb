//! Arbitrary bytes into everything that reads from the radio: the stream accumulator, then the
//! link's decode, authentication and replay check. Nothing may panic, and every frame is counted.
#![no_main]

use libfuzzer_sys::fuzz_target;
use protocol::{Feed, FrameAccumulator, Link, MAX_FRAME_LEN, RobotId, TeamKey};

fuzz_target!(|data: &[u8]| {
    let mut link = Link::<16>::new(&TeamKey(*b"hetform fuzz key"), RobotId(0));
    let _ = link.accept(data);
    let mut acc = FrameAccumulator::<MAX_FRAME_LEN>::new();
    let mut rest = data;
    let mut frames = 1;
    loop {
        match acc.feed(rest) {
            Feed::Consumed => break,
            Feed::Frame { frame, remaining } => {
                let _ = link.accept(frame);
                frames += 1;
                rest = remaining;
            }
            Feed::Overflow { remaining } => rest = remaining,
        }
    }
    assert_eq!(link.stats().total(), frames);
});
