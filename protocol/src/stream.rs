//! Reassembling frames from a byte stream (a UART, a USB CDC link) delivered in chunks of any size.

/// What one call of [`FrameAccumulator::feed`] found.
#[derive(Debug, PartialEq, Eq)]
pub enum Feed<'buf, 'input> {
    /// The whole chunk was consumed; no frame is complete yet.
    Consumed,
    /// A complete wire frame (without its delimiter), and the part of the chunk not yet fed.
    Frame {
        /// The frame, ready for [`crate::Link::accept`].
        frame: &'buf [u8],
        /// Feed this next.
        remaining: &'input [u8],
    },
    /// A frame grew beyond the buffer: it is dropped up to its delimiter. Feed `remaining` next.
    Overflow {
        /// Feed this next.
        remaining: &'input [u8],
    },
}

/// Collects bytes up to each 0x00 delimiter in a fixed buffer of `N` bytes.
///
/// Empty frames (runs of delimiters) are skipped. A frame longer than `N` is dropped whole, and
/// the accumulator resynchronises at the next delimiter.
#[derive(Debug, Clone)]
pub struct FrameAccumulator<const N: usize> {
    buf: [u8; N],
    len: usize,
    overflowed: bool,
}

impl<const N: usize> Default for FrameAccumulator<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> FrameAccumulator<N> {
    /// An empty accumulator.
    pub const fn new() -> Self {
        Self {
            buf: [0; N],
            len: 0,
            overflowed: false,
        }
    }

    /// Feeds a chunk; call again with `remaining` until [`Feed::Consumed`].
    pub fn feed<'buf, 'input>(&'buf mut self, chunk: &'input [u8]) -> Feed<'buf, 'input> {
        let mut input = chunk;
        while let Some((&byte, rest)) = input.split_first() {
            input = rest;
            if byte == 0 {
                let (len, overflowed) = (self.len, self.overflowed);
                self.len = 0;
                self.overflowed = false;
                if overflowed {
                    return Feed::Overflow { remaining: input };
                }
                if len > 0 {
                    return Feed::Frame {
                        frame: &self.buf[..len],
                        remaining: input,
                    };
                }
            } else if let Some(slot) = self.buf.get_mut(self.len) {
                *slot = byte;
                self.len += 1;
            } else {
                self.overflowed = true;
            }
        }
        Feed::Consumed
    }

    /// Drops a partial frame (after a link reset).
    pub fn reset(&mut self) {
        self.len = 0;
        self.overflowed = false;
    }
}
