//! One JSON line on the chip's report line (semihosting, or the STM32F405's UART), without
//! `core::fmt` (which would add several KiB to the robot image's flash figure): integers,
//! fixed-point numbers, booleans.

pub use crate::chip::exit;

/// A JSON object being written into a fixed buffer; [`Json::print`] sends it as one line.
#[derive(Debug)]
pub struct Json {
    buf: [u8; 2048],
    len: usize,
    first: bool,
}

impl Default for Json {
    fn default() -> Self {
        Self::new()
    }
}

impl Json {
    /// An empty object.
    pub const fn new() -> Self {
        let mut buf = [0u8; 2048];
        buf[0] = b'{';
        Self {
            buf,
            len: 1,
            first: true,
        }
    }

    fn raw(&mut self, bytes: &[u8]) {
        // A full buffer truncates: the host then rejects the line as malformed JSON.
        let end = (self.len + bytes.len()).min(self.buf.len());
        let n = end - self.len;
        self.buf[self.len..end].copy_from_slice(&bytes[..n]);
        self.len = end;
    }

    fn key(&mut self, key: &str) {
        if !self.first {
            self.raw(b",");
        }
        self.first = false;
        self.raw(b"\"");
        self.raw(key.as_bytes());
        self.raw(b"\":");
    }

    fn digits(&mut self, mut v: u64) {
        let mut tmp = [0u8; 20];
        let mut i = tmp.len();
        loop {
            i -= 1;
            tmp[i] = b'0' + (v % 10) as u8;
            v /= 10;
            if v == 0 {
                break;
            }
        }
        self.raw(&tmp[i..]);
    }

    /// `"key": v`.
    pub fn uint(&mut self, key: &str, v: u64) -> &mut Self {
        self.key(key);
        self.digits(v);
        self
    }

    /// `"key": v`, signed.
    pub fn int(&mut self, key: &str, v: i64) -> &mut Self {
        self.key(key);
        if v < 0 {
            self.raw(b"-");
        }
        self.digits(v.unsigned_abs());
        self
    }

    /// `"key": v` with three decimals (`null` if not finite).
    pub fn num(&mut self, key: &str, v: f32) -> &mut Self {
        self.key(key);
        if !v.is_finite() {
            self.raw(b"null");
            return self;
        }
        if v < 0.0 {
            self.raw(b"-");
        }
        let milli = (v.abs() * 1000.0 + 0.5) as u64;
        self.digits(milli / 1000);
        self.raw(b".");
        let frac = milli % 1000;
        self.raw(&[
            b'0' + (frac / 100) as u8,
            b'0' + (frac / 10 % 10) as u8,
            b'0' + (frac % 10) as u8,
        ]);
        self
    }

    /// `"key": true|false`.
    pub fn boolean(&mut self, key: &str, v: bool) -> &mut Self {
        self.key(key);
        self.raw(if v { b"true" } else { b"false" });
        self
    }

    /// `"key": "v"` (v must need no escaping).
    pub fn text(&mut self, key: &str, v: &str) -> &mut Self {
        self.key(key);
        self.raw(b"\"");
        self.raw(v.as_bytes());
        self.raw(b"\"");
        self
    }

    /// Closes the object and writes it to the report line as one line.
    pub fn print(&mut self) {
        self.raw(b"}\n");
        crate::chip::write(&self.buf[..self.len]);
    }

    /// The chip's name and what its start-up did: `board`, `sysclk_hz`, `clocks_configured`.
    pub fn chip(&mut self, boot: &crate::chip::Boot) -> &mut Self {
        self.text("board", crate::chip::BOARD)
            .uint("sysclk_hz", boot.sysclk_hz as u64)
            .boolean("clocks_configured", boot.clocks_configured)
    }
}
