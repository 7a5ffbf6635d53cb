//! Authentication: a truncated AES-128-CMAC under the team key, and per-sender replay windows.
//!
//! The tag is the first [`TAG_LEN`] bytes of the CMAC, as IEEE 802.15.4 truncates its MIC
//! (MIC-32). What that buys and costs is in `SPEC.md`.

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

/// Bits of history a [`ReplayWindow`] keeps: frames reordered by up to this many are still accepted.
pub const REPLAY_WINDOW: u32 = 64;

/// One sender's replay window (the sliding bitmap of RFC 4303, IPsec ESP).
///
/// A sequence number is fresh if it is above the highest seen, or within [`REPLAY_WINDOW`] below it
/// and not seen yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReplayWindow {
    highest: u32,
    /// Bit k set: `highest - k` was seen.
    seen: u64,
}

impl ReplayWindow {
    /// A window that has seen nothing: the first frame of a sender is fresh, whatever its number.
    pub const fn new() -> Self {
        Self {
            highest: 0,
            seen: 0,
        }
    }

    /// Whether `seq` would be accepted.
    pub fn is_fresh(&self, seq: u32) -> bool {
        if self.seen == 0 || seq > self.highest {
            return true;
        }
        let age = self.highest - seq;
        age < REPLAY_WINDOW && self.seen & (1u64 << age) == 0
    }

    /// Records `seq` as seen. Call only after [`Self::is_fresh`] said yes and the frame was accepted.
    pub fn mark(&mut self, seq: u32) {
        if self.seen == 0 {
            self.highest = seq;
            self.seen = 1;
        } else if seq > self.highest {
            let shift = seq - self.highest;
            self.seen = if shift >= REPLAY_WINDOW {
                0
            } else {
                self.seen << shift
            };
            self.seen |= 1;
            self.highest = seq;
        } else {
            let age = self.highest - seq;
            if age < REPLAY_WINDOW {
                self.seen |= 1u64 << age;
            }
        }
    }

    /// The highest sequence number seen, if any.
    pub fn highest(&self) -> Option<u32> {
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
        let mut w = ReplayWindow::new();
        for seq in [10, 12, 11, 13] {
            assert!(w.is_fresh(seq));
            w.mark(seq);
        }
        for seq in [10, 11, 12, 13] {
            assert!(!w.is_fresh(seq), "{seq} replayed");
        }
        assert!(w.is_fresh(9)); // inside the window, never seen
        w.mark(200);
        assert!(!w.is_fresh(200 - REPLAY_WINDOW)); // fell out of the window
        assert!(w.is_fresh(200 - REPLAY_WINDOW + 1));
        assert_eq!(w.highest(), Some(200));
    }
}
