//! Authentication: a truncated AES-128-CMAC under a key derived from the team key for each key
//! epoch, and per-sender replay windows over the frames' (slot, index) stamps.
//!
//! The tag is the first [`TAG_LEN`] bytes of the CMAC, as IEEE 802.15.4 truncates its MIC
//! (MIC-32). What that buys and costs is in `SPEC.md`.

use crate::units::Slot;
use aes::Aes128;
use cmac::{Cmac, KeyInit, Mac};

/// Bytes of MAC each frame carries.
pub const TAG_LEN: usize = 4;

/// The team's shared 128-bit key. A robot follows only frames made under it.
#[derive(Clone, PartialEq, Eq)]
pub struct TeamKey(pub [u8; 16]);

impl core::fmt::Debug for TeamKey {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("TeamKey(..)") // never print a key
    }
}

/// The label of the epoch-key derivation ([`epoch_key`]).
pub const EPOCH_KEY_LABEL: &[u8] = b"hetform epoch key";

/// The MAC key of key epoch `epoch` (slots `epoch · 2¹⁶ ..`, see [`crate::units::EPOCH_SLOTS`]):
/// NIST SP 800-108r1's KDF in counter mode with AES-128-CMAC as the PRF, one block,
///
/// ```text
/// K_epoch = CMAC(K_team, [1]₃₂ | "hetform epoch key" | 0x00 | [epoch]₃₂ | [128]₃₂)
/// ```
///
/// (integers big-endian). Each epoch's frames are authenticated under their own key, so the
/// per-sender freshness counters start afresh every epoch and never run out.
pub fn epoch_key(team: &TeamKey, epoch: u32) -> TeamKey {
    // One PRF block, written out: a library KBKDF (RustCrypto's `kbkdf`, against which a test
    // checks this) also runs its double-pipeline PRF in counter mode, a second CMAC and key
    // schedule, and needs more stack than a 16 KiB robot has at boot.
    let mut mac = Cmac::<Aes128>::new(&team.0.into());
    mac.update(&1u32.to_be_bytes());
    mac.update(EPOCH_KEY_LABEL);
    mac.update(&[0]);
    mac.update(&epoch.to_be_bytes());
    mac.update(&128u32.to_be_bytes());
    TeamKey(mac.finalize().into_bytes().into())
}

/// A keyed CMAC: the AES key schedule and CMAC subkeys are computed once, at construction.
#[derive(Clone)]
pub struct Authenticator {
    keyed: Cmac<Aes128>,
}

impl core::fmt::Debug for Authenticator {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("Authenticator(..)")
    }
}

impl Authenticator {
    /// Expands the key (one AES key schedule and one block encryption for the CMAC subkeys).
    pub fn new(key: &TeamKey) -> Self {
        Self {
            keyed: Cmac::<Aes128>::new(&key.0.into()),
        }
    }

    /// The authenticator of key epoch `epoch` of the team `team` ([`epoch_key`]).
    pub fn for_epoch(team: &TeamKey, epoch: u32) -> Self {
        Self::new(&epoch_key(team, epoch))
    }

    /// The truncated tag of `data`: ⌈len/16⌉ AES block encryptions.
    pub fn tag(&self, data: &[u8]) -> [u8; TAG_LEN] {
        let mut mac = self.keyed.clone();
        mac.update(data);
        let full = mac.finalize().into_bytes();
        let mut tag = [0; TAG_LEN];
        tag.copy_from_slice(&full[..TAG_LEN]);
        tag
    }

    /// Whether `tag` is the truncated tag of `data`, compared in constant time.
    pub fn verify(&self, data: &[u8], tag: &[u8]) -> bool {
        let mut mac = self.keyed.clone();
        mac.update(data);
        tag.len() == TAG_LEN && mac.verify_truncated_left(tag).is_ok()
    }
}

/// Frames one sender may send in one slot: indices `0..FRAMES_PER_SLOT`. A robot sends a few a
/// slot (a heartbeat, its pose, a command and its offsets, a team event); 32 leaves room.
pub const FRAMES_PER_SLOT: u8 = 32;

/// What makes a frame fresh: the slot it was sent in and its index among the sender's frames of
/// that slot. Stamps of one sender strictly increase, slot first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Stamp {
    /// The sender's team slot.
    pub slot: Slot,
    /// 0 for the sender's first frame in that slot, then 1, 2, ... below [`FRAMES_PER_SLOT`].
    pub index: u8,
}

impl Stamp {
    /// The stamp as one number, slot first: the order of stamps. Only for valid indices
    /// (below [`FRAMES_PER_SLOT`]), which decoding checks.
    pub const fn ordinal(self) -> u64 {
        self.slot.0 as u64 * FRAMES_PER_SLOT as u64 + self.index as u64
    }
}

/// Bits of history a [`ReplayWindow`] keeps: frames reordered by up to this many stamps (two
/// slots' worth) are still accepted.
pub const REPLAY_WINDOW: u64 = 2 * FRAMES_PER_SLOT as u64;

/// One sender's replay window (the sliding bitmap of RFC 4303, IPsec ESP) over its stamps'
/// ordinals.
///
/// A stamp is fresh if it is above the highest seen, or within [`REPLAY_WINDOW`] below it and not
/// seen yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReplayWindow {
    highest: u64,
    /// Bit k set: `highest - k` was seen.
    seen: u64,
}

impl ReplayWindow {
    /// A window that has seen nothing: the first frame of a sender is fresh, whatever its stamp.
    pub const fn new() -> Self {
        Self {
            highest: 0,
            seen: 0,
        }
    }

    /// Whether `stamp` would be accepted.
    pub fn is_fresh(&self, stamp: Stamp) -> bool {
        let n = stamp.ordinal();
        if self.seen == 0 || n > self.highest {
            return true;
        }
        let age = self.highest - n;
        age < REPLAY_WINDOW && self.seen & (1u64 << age) == 0
    }

    /// Records `stamp` as seen. Call only after [`Self::is_fresh`] said yes and the frame was
    /// accepted.
    pub fn mark(&mut self, stamp: Stamp) {
        let n = stamp.ordinal();
        if self.seen == 0 {
            self.highest = n;
            self.seen = 1;
        } else if n > self.highest {
            let shift = n - self.highest;
            self.seen = if shift >= REPLAY_WINDOW {
                0
            } else {
                self.seen << shift
            };
            self.seen |= 1;
            self.highest = n;
        } else {
            let age = self.highest - n;
            if age < REPLAY_WINDOW {
                self.seen |= 1u64 << age;
            }
        }
    }

    /// The highest stamp's ordinal seen, if any.
    pub fn highest(&self) -> Option<u64> {
        (self.seen != 0).then_some(self.highest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cmac_matches_rfc_4493_example_2() {
        // RFC 4493, section 4, Example 2: a 16-byte message.
        let key = TeamKey([
            0x2b, 0x7e, 0x15, 0x16, 0x28, 0xae, 0xd2, 0xa6, 0xab, 0xf7, 0x15, 0x88, 0x09, 0xcf,
            0x4f, 0x3c,
        ]);
        let msg = [
            0x6b, 0xc1, 0xbe, 0xe2, 0x2e, 0x40, 0x9f, 0x96, 0xe9, 0x3d, 0x7e, 0x11, 0x73, 0x93,
            0x17, 0x2a,
        ];
        let auth = Authenticator::new(&key);
        assert_eq!(auth.tag(&msg), [0x07, 0x0a, 0x16, 0xb4]);
        assert!(auth.verify(&msg, &[0x07, 0x0a, 0x16, 0xb4]));
        assert!(!auth.verify(&msg, &[0x07, 0x0a, 0x16, 0xb5]));
        assert!(!auth.verify(&msg, &[0x07, 0x0a, 0x16]));
    }

    #[test]
    fn replay_window_accepts_reordering_and_rejects_repeats() {
        let st = |slot: u32, index: u8| Stamp {
            slot: Slot(slot),
            index,
        };
        let mut w = ReplayWindow::new();
        for s in [st(10, 0), st(10, 2), st(10, 1), st(11, 0)] {
            assert!(w.is_fresh(s));
            w.mark(s);
        }
        for s in [st(10, 0), st(10, 1), st(10, 2), st(11, 0)] {
            assert!(!w.is_fresh(s), "{s:?} replayed");
        }
        assert!(w.is_fresh(st(10, 9))); // inside the window, never seen
        assert!(w.is_fresh(st(9, 31))); // one slot back: still inside
        assert!(!w.is_fresh(st(8, 31))); // two slots back: out of the window
        w.mark(st(200, 0));
        assert!(!w.is_fresh(st(198, 0))); // fell out of the window
        assert!(w.is_fresh(st(198, 1)));
        assert_eq!(w.highest(), Some(200 * 32));
    }

    #[test]
    fn epoch_keys_differ_by_epoch_and_team_and_follow_sp_800_108() {
        use kbkdf::{Counter, Kbkdf, Params};
        let team = TeamKey(*b"hetform test key");
        let k0 = epoch_key(&team, 0);
        assert_ne!(k0, epoch_key(&team, 1));
        assert_ne!(k0, epoch_key(&TeamKey(*b"another team key"), 0));
        assert_ne!(k0, team);
        // RustCrypto's SP 800-108 counter mode with CMAC-AES128 derives the same keys.
        for epoch in [0, 1, 7, 258, u32::MAX] {
            let context = epoch.to_be_bytes();
            let params = Params::builder(&team.0)
                .with_label(EPOCH_KEY_LABEL)
                .with_context(&context)
                .build();
            let theirs = Counter::<Cmac<Aes128>, Aes128>::default()
                .derive(params)
                .unwrap();
            assert_eq!(
                epoch_key(&team, epoch).0,
                <[u8; 16]>::from(theirs),
                "epoch {epoch}"
            );
        }
    }
}
