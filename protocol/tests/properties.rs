//! Property tests of the promise in the crate docs: every message round-trips within 32 bytes, and
//! no input, random or mutated, panics the decoder or gets a changed frame accepted.

mod common;

use common::{KEY, message};
use proptest::prelude::*;
use protocol::*;

fn encode(message: &Message, sender: u8, seq: u32) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    encode_frame(
        &Authenticator::new(&KEY),
        RobotId(sender),
        seq,
        message,
        &mut buf,
    )
    .unwrap()
    .to_vec()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn every_message_round_trips_within_the_payload(m in message(), sender in 0u8..8, seq in any::<u32>()) {
        let wire = encode(&m, sender, seq);
        prop_assert!(wire.len() <= RADIO_PAYLOAD_LEN);
        let mut body = [0u8; 64];
        prop_assert!(postcard::to_slice(&m, &mut body).unwrap().len() <= Message::MAX_BODY_LEN);
        let frame = decode_frame(&Authenticator::new(&KEY), &wire).unwrap();
        prop_assert_eq!(frame, Frame { sender: RobotId(sender), seq, message: m });
    }

    #[test]
    fn random_bytes_never_panic_and_are_counted(bytes in proptest::collection::vec(any::<u8>(), 0..80)) {
        let mut link = Link::<8>::new(&KEY, RobotId(0), 0);
        let _ = link.accept(&bytes);
        prop_assert_eq!(link.stats().total(), 1);
    }

    #[test]
    fn a_changed_frame_is_never_accepted(
        m in message(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..4),
    ) {
        let wire = encode(&m, 1, 5);
        let mut bad = wire.clone();
        for (at, value) in edits {
            let i = at.index(bad.len());
            bad[i] = value;
        }
        prop_assume!(bad != wire);
        let mut link = Link::<8>::new(&KEY, RobotId(0), 0);
        prop_assert!(link.accept(&bad).is_err());
        prop_assert_eq!(link.stats().accepted, 0);
        // ...and the link still takes the genuine frame afterwards.
        prop_assert!(link.accept(&wire).is_ok());
    }

    #[test]
    fn a_single_bit_flip_is_caught_by_the_crc(m in message(), bit in any::<prop::sample::Index>()) {
        // Flip a bit of the raw frame (before COBS), as radio noise would.
        let wire = encode(&m, 1, 5);
        let mut raw = [0u8; 64];
        let n = cobs::decode(&wire, &mut raw).unwrap().frame_size();
        let b = bit.index(n * 8);
        raw[b / 8] ^= 1 << (b % 8);
        let mut rewired = vec![0u8; 64];
        let len = cobs::encode(&raw[..n], &mut rewired);
        rewired.truncate(len);
        let result = decode_frame(&Authenticator::new(&KEY), &rewired);
        // The version byte is checked first; every other bit is the CRC's.
        if b / 8 == 0 {
            prop_assert!(matches!(result, Err(Error::DecodeVersion(_))));
        } else {
            prop_assert_eq!(result, Err(Error::DecodeCrc));
        }
    }

    #[test]
    fn truncated_and_extended_frames_are_rejected(m in message(), cut in any::<prop::sample::Index>(), extra in proptest::collection::vec(1u8..=255, 1..6)) {
        let wire = encode(&m, 1, 5);
        let body = &wire[..wire.len() - 1];
        let short = &body[..cut.index(body.len())];
        prop_assert!(decode_frame(&Authenticator::new(&KEY), short).is_err());
        let mut long = body.to_vec();
        long.extend_from_slice(&extra);
        prop_assert!(decode_frame(&Authenticator::new(&KEY), &long).is_err());
    }

    #[test]
    fn streams_reassemble_whatever_the_chunking(
        ms in proptest::collection::vec(message(), 1..6),
        cuts in proptest::collection::vec(1usize..40, 1..20),
    ) {
        let mut tx = Link::<8>::new(&KEY, RobotId(2), 100);
        let mut stream = vec![0u8]; // a leading delimiter, as after a line reset
        for m in &ms {
            let mut buf = [0u8; MAX_FRAME_LEN];
            stream.extend_from_slice(tx.encode(m, &mut buf).unwrap());
        }
        let mut rx = Link::<8>::new(&KEY, RobotId(0), 0);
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
    let stranger = Authenticator::new(&TeamKey(*b"not the team key"));
    let wire = encode_frame(&stranger, RobotId(1), 1, &m, &mut buf).unwrap();
    let mut link = Link::<8>::new(&KEY, RobotId(0), 0);
    assert_eq!(link.accept(wire), Err(Error::DecodeAuth));
    assert_eq!(link.stats().forged, 1);
    assert_eq!(link.stats().accepted, 0);
}

#[test]
fn replays_are_dropped_and_counted_but_reordering_is_not_a_replay() {
    let m = message_fixture();
    let frames: Vec<Vec<u8>> = (10..14).map(|seq| encode(&m, 1, seq)).collect();
    let mut link = Link::<8>::new(&KEY, RobotId(0), 0);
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
fn unassigned_senders_may_only_claim_a_slot() {
    let claim = Message::SlotClaim(SlotClaim {
        nonce: 1,
        slot: Slot(9),
        wanted: RobotId(4),
        role: Role::Dependent,
        body: Body::Legged,
    });
    let mut link = Link::<8>::new(&KEY, RobotId(0), 0);
    let wire = encode(&claim, RobotId::UNASSIGNED.0, 0);
    assert!(link.accept(&wire).is_ok());
    let wire = encode(&message_fixture(), RobotId::UNASSIGNED.0, 1);
    assert_eq!(link.accept(&wire), Err(Error::DecodeUnassignedSender));
    let wire = encode(&message_fixture(), 8, 1);
    assert_eq!(link.accept(&wire), Err(Error::DecodeUnknownSender));
    assert_eq!(link.stats().malformed, 2);
}

#[test]
fn a_stream_resynchronises_after_garbage_and_overflow() {
    let m = message_fixture();
    let good = encode(&m, 1, 1);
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
    assert_eq!(
        decode_frame(&Authenticator::new(&KEY), frame)
            .unwrap()
            .message,
        m
    );
    assert!(remaining.is_empty());
}

#[test]
fn sequence_numbers_are_never_reused() {
    let mut link = Link::<8>::new(&KEY, RobotId(1), u32::MAX - 1);
    let mut buf = [0u8; MAX_FRAME_LEN];
    assert!(link.encode(&message_fixture(), &mut buf).is_ok());
    assert_eq!(
        link.encode(&message_fixture(), &mut buf),
        Err(Error::EncodeSequenceExhausted)
    );
    let mut tiny = [0u8; 8];
    assert_eq!(
        Link::<8>::new(&KEY, RobotId(1), 0).encode(&message_fixture(), &mut tiny),
        Err(Error::EncodeBufferTooSmall)
    );
}

fn message_fixture() -> Message {
    Message::Event(TeamEvent {
        slot: Slot(77),
        kind: EventKind::Halt,
    })
}
