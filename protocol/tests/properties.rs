//! Property tests of the promise in the crate docs: every message round-trips within 32 bytes, and
//! no input, random or mutated, panics the decoder or gets a changed frame accepted.

mod common;

use common::{KEY, message, stamp};
use proptest::prelude::*;
use protocol::*;

/// The stamp of most fixtures: slot 5 of epoch 0, the first frame of the slot.
const S5: Stamp = Stamp {
    slot: Slot(5),
    index: 0,
};

fn auth(stamp: Stamp) -> Authenticator {
    Authenticator::for_epoch(&KEY, stamp.slot.epoch())
}

fn encode(message: &Message, sender: u8, stamp: Stamp) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    encode_frame(&auth(stamp), RobotId(sender), stamp, message, &mut buf)
        .unwrap()
        .to_vec()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn every_message_round_trips_within_the_payload(m in message(), sender in 0u8..8, stamp in stamp()) {
        let wire = encode(&m, sender, stamp);
        prop_assert!(wire.len() <= RADIO_PAYLOAD_LEN);
        let mut body = [0u8; 64];
        prop_assert!(postcard::to_slice(&m, &mut body).unwrap().len() <= Message::MAX_BODY_LEN);
        let frame = decode_frame(&auth(stamp), &wire).unwrap();
        prop_assert_eq!(frame, Frame { sender: RobotId(sender), stamp, message: m.clone() });
        // Under any other epoch's key the frame is a forgery.
        let other = Authenticator::for_epoch(&KEY, stamp.slot.epoch() ^ 1);
        prop_assert_eq!(decode_frame(&other, &wire), Err(Error::DecodeAuth));
        // A receiver picks the key from the header, whatever its own clock within one epoch.
        let mut link = Link::<8>::new(&KEY, RobotId(9));
        link.set_clock(Some(stamp.slot));
        prop_assert_eq!(link.accept(&wire).map(|f| f.message), Ok(m));
    }

    #[test]
    fn random_bytes_never_panic_and_are_counted(bytes in proptest::collection::vec(any::<u8>(), 0..80)) {
        let mut link = Link::<8>::new(&KEY, RobotId(0));
        let _ = link.accept(&bytes);
        prop_assert_eq!(link.stats().total(), 1);
    }

    #[test]
    fn a_changed_frame_is_never_accepted(
        m in message(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..4),
    ) {
        let wire = encode(&m, 1, S5);
        let mut bad = wire.clone();
        for (at, value) in edits {
            let i = at.index(bad.len());
            bad[i] = value;
        }
        prop_assume!(bad != wire);
        let mut link = Link::<8>::new(&KEY, RobotId(0));
        prop_assert!(link.accept(&bad).is_err());
        prop_assert_eq!(link.stats().accepted, 0);
        // ...and the link still takes the genuine frame afterwards.
        prop_assert!(link.accept(&wire).is_ok());
    }

    #[test]
    fn a_single_bit_flip_is_caught_by_the_crc(m in message(), bit in any::<prop::sample::Index>()) {
        // Flip a bit of the raw frame (before COBS), as radio noise would.
        let wire = encode(&m, 1, S5);
        let mut raw = [0u8; 64];
        let n = cobs::decode(&wire, &mut raw).unwrap().frame_size();
        let b = bit.index(n * 8);
        raw[b / 8] ^= 1 << (b % 8);
        let mut rewired = vec![0u8; 64];
        let len = cobs::encode(&raw[..n], &mut rewired);
        rewired.truncate(len);
        let result = decode_frame(&auth(S5), &rewired);
        // The version byte is checked first; every other bit is the CRC's.
        if b / 8 == 0 {
            prop_assert!(matches!(result, Err(Error::DecodeVersion(_))));
        } else {
            prop_assert_eq!(result, Err(Error::DecodeCrc));
        }
    }

    #[test]
    fn truncated_and_extended_frames_are_rejected(m in message(), cut in any::<prop::sample::Index>(), extra in proptest::collection::vec(1u8..=255, 1..6)) {
        let wire = encode(&m, 1, S5);
        let body = &wire[..wire.len() - 1];
        let short = &body[..cut.index(body.len())];
        prop_assert!(decode_frame(&auth(S5), short).is_err());
        let mut long = body.to_vec();
        long.extend_from_slice(&extra);
        prop_assert!(decode_frame(&auth(S5), &long).is_err());
    }

    #[test]
    fn streams_reassemble_whatever_the_chunking(
        ms in proptest::collection::vec(message(), 1..6),
        cuts in proptest::collection::vec(1usize..40, 1..20),
    ) {
        let mut tx = Link::<8>::new(&KEY, RobotId(2));
        let mut stream = vec![0u8]; // a leading delimiter, as after a line reset
        for m in &ms {
            let mut buf = [0u8; MAX_FRAME_LEN];
            stream.extend_from_slice(tx.encode(Slot(100), m, &mut buf).unwrap());
        }
        let mut rx = Link::<8>::new(&KEY, RobotId(0));
        let mut acc = FrameAccumulator::<MAX_FRAME_LEN>::new();
        let mut got = Vec::new();
        let mut rest: &[u8] = &stream;
        let mut cuts = cuts.into_iter().cycle();
        while !rest.is_empty() {
            let n = cuts.next().unwrap().min(rest.len());
            let (mut chunk, tail) = rest.split_at(n);
            rest = tail;
            loop {
                match acc.feed(chunk) {
                    Feed::Consumed => break,
                    Feed::Frame { frame, remaining } => {
                        got.push(rx.accept(frame).unwrap().message);
                        chunk = remaining;
                    }
                    Feed::Overflow { .. } => prop_assert!(false, "no frame is too long"),
                }
            }
        }
        prop_assert_eq!(got, ms);
    }
}

#[test]
fn forged_frames_are_dropped_and_counted() {
    let m = message_fixture();
    let mut buf = [0u8; MAX_FRAME_LEN];
    let stranger = Authenticator::for_epoch(&TeamKey(*b"not the team key"), 0);
    let wire = encode_frame(&stranger, RobotId(1), S5, &m, &mut buf).unwrap();
    let mut link = Link::<8>::new(&KEY, RobotId(0));
    assert_eq!(link.accept(wire), Err(Error::DecodeAuth));
    // The team key itself is not the MAC key: a frame made under it is a forgery too.
    let wire = encode_frame(&Authenticator::new(&KEY), RobotId(1), S5, &m, &mut buf).unwrap();
    assert_eq!(link.accept(wire), Err(Error::DecodeAuth));
    assert_eq!(link.stats().forged, 2);
    assert_eq!(link.stats().accepted, 0);
}

#[test]
fn replays_are_dropped_and_counted_but_reordering_is_not_a_replay() {
    let m = message_fixture();
    let stamps = [(10, 0), (10, 1), (11, 0), (11, 1)].map(|(slot, index)| Stamp {
        slot: Slot(slot),
        index,
    });
    let frames: Vec<Vec<u8>> = stamps.iter().map(|&s| encode(&m, 1, s)).collect();
    let mut link = Link::<8>::new(&KEY, RobotId(0));
    for i in [0, 2, 1, 3] {
        assert!(link.accept(&frames[i]).is_ok(), "frame {i}");
    }
    for f in &frames {
        assert_eq!(link.accept(f), Err(Error::DecodeReplay));
    }
    assert_eq!(link.stats().replayed, 4);
    assert_eq!(link.stats().accepted, 4);
}

#[test]
fn a_receiver_that_knows_the_clock_verifies_only_neighbouring_epochs() {
    let m = message_fixture();
    let at = |epoch: u32| Stamp {
        slot: Slot(epoch * EPOCH_SLOTS + 7),
        index: 0,
    };
    let mut link = Link::<8>::new(&KEY, RobotId(0));
    link.set_clock(Some(at(10).slot));
    for (epoch, ok) in [(9, true), (10, true), (11, true), (12, false), (1, false)] {
        let result = link.accept(&encode(&m, epoch as u8 % 8, at(epoch)));
        assert_eq!(result.is_ok(), ok, "epoch {epoch}: {result:?}");
    }
    assert_eq!(link.stats().out_of_epoch, 2);
    // Without a clock (a robot that has not heard its team) any epoch is verified.
    link.set_clock(None);
    assert!(link.accept(&encode(&m, 5, at(4000))).is_ok());
}

#[test]
fn unassigned_senders_may_only_claim_a_slot() {
    let claim = Message::SlotClaim(SlotClaim {
        nonce: 1,
        wanted: RobotId(4),
        role: Role::Dependent,
        body: Body::Legged,
    });
    let mut link = Link::<8>::new(&KEY, RobotId(0));
    let wire = encode(&claim, RobotId::UNASSIGNED.0, S5);
    assert!(link.accept(&wire).is_ok());
    let wire = encode(&message_fixture(), RobotId::UNASSIGNED.0, S5);
    assert_eq!(link.accept(&wire), Err(Error::DecodeUnassignedSender));
    let wire = encode(&message_fixture(), 8, S5);
    assert_eq!(link.accept(&wire), Err(Error::DecodeUnknownSender));
    assert_eq!(link.stats().malformed, 2);
}

#[test]
fn a_stream_resynchronises_after_garbage_and_overflow() {
    let m = message_fixture();
    let good = encode(&m, 1, S5);
    let mut stream = vec![0x55; 100]; // a long run without a delimiter: overflows
    stream.push(0);
    stream.extend_from_slice(&good);
    let mut acc = FrameAccumulator::<MAX_FRAME_LEN>::new();
    let Feed::Overflow { remaining } = acc.feed(&stream) else {
        panic!("expected an overflow")
    };
    let Feed::Frame { frame, remaining } = acc.feed(remaining) else {
        panic!("expected the good frame")
    };
    assert_eq!(decode_frame(&auth(S5), frame).unwrap().message, m);
    assert!(remaining.is_empty());
}

#[test]
fn stamps_are_never_reused_and_never_run_out() {
    let mut link = Link::<8>::new(&KEY, RobotId(1));
    let mut buf = [0u8; MAX_FRAME_LEN];
    let m = message_fixture();
    for index in 0..FRAMES_PER_SLOT {
        link.encode(Slot(7), &m, &mut buf).unwrap();
        assert_eq!(link.last_sent().map(|s| s.index), Some(index));
    }
    assert_eq!(
        link.encode(Slot(7), &m, &mut buf),
        Err(Error::EncodeSlotFull)
    );
    // The next slot starts afresh, at any slot, across epochs, up to the last slot of all.
    for slot in [8, EPOCH_SLOTS, 5 * EPOCH_SLOTS + 3, u32::MAX] {
        link.encode(Slot(slot), &m, &mut buf).unwrap();
        assert_eq!(
            link.last_sent(),
            Some(Stamp {
                slot: Slot(slot),
                index: 0
            })
        );
    }
    // A clock set back would reuse stamps: refused until it has passed.
    let mut link = Link::<8>::new(&KEY, RobotId(1));
    link.encode(Slot(100), &m, &mut buf).unwrap();
    assert_eq!(
        link.encode(Slot(99), &m, &mut buf),
        Err(Error::EncodeClockBehind)
    );
    let mut tiny = [0u8; 8];
    assert_eq!(
        link.encode(Slot(101), &m, &mut tiny),
        Err(Error::EncodeBufferTooSmall)
    );
}

#[test]
fn an_index_beyond_the_slot_is_malformed_even_when_authentic() {
    // Built by hand: `encode_frame` refuses such an index.
    let m = message_fixture();
    let mut body = [0u8; 32];
    let body = postcard::to_slice(&m, &mut body).unwrap();
    let mut raw = vec![PROTOCOL_VERSION, 1, 5, 0, 0, 0, FRAMES_PER_SLOT];
    raw.extend_from_slice(body);
    let tag = auth(S5).tag(&raw);
    raw.extend_from_slice(&tag);
    let crc = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740).checksum(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    let mut wire = vec![0u8; 64];
    let n = cobs::encode(&raw, &mut wire);
    wire.truncate(n);
    assert_eq!(decode_frame(&auth(S5), &wire), Err(Error::DecodeStamp));
}

fn message_fixture() -> Message {
    Message::Event(EventKind::Halt)
}
