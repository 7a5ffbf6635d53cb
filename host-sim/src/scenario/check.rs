//! The one mechanism every scenario value is checked by: a [`Checker`] walks the scenario, each
//! number against its [`Quantity`] (a range with its unit; NaN and infinities are never in
//! one), and gathers the failures as [`FieldError`]s by their path in the file.

use std::fmt::Write;

use super::FieldError;

/// One end of a range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum End {
    /// The value may equal it.
    Closed(f64),
    /// The value must not reach it.
    Open(f64),
}

/// What a number measures: its range, and its unit for messages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantity {
    /// The least value.
    pub lo: End,
    /// The greatest value.
    pub hi: End,
    /// "metres", "seconds", "" ...
    pub unit: &'static str,
    /// Why the range is what it is, when it is not obvious.
    pub why: &'static str,
}

impl Quantity {
    /// `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self {
            lo: End::Closed(lo),
            hi: End::Closed(hi),
            unit,
            why: "",
        }
    }

    /// `(lo, hi)`.
    pub const fn open(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self {
            lo: End::Open(lo),
            hi: End::Open(hi),
            unit,
            why: "",
        }
    }

    /// `(0, hi]`.
    pub const fn positive(hi: f64, unit: &'static str) -> Self {
        Self {
            lo: End::Open(0.0),
            hi: End::Closed(hi),
            unit,
            why: "",
        }
    }

    /// This range, with the reason for it.
    pub const fn because(mut self, why: &'static str) -> Self {
        self.why = why;
        self
    }

    /// This range with another lower end.
    pub const fn from(mut self, lo: End) -> Self {
        self.lo = lo;
        self
    }

    /// This range with another upper end.
    pub const fn to(mut self, hi: End) -> Self {
        self.hi = hi;
        self
    }

    /// Whether `v` lies in the range (never for NaN or an infinity).
    pub fn admits(&self, v: f64) -> bool {
        let lo = match self.lo {
            End::Closed(l) => v >= l,
            End::Open(l) => v > l,
        };
        let hi = match self.hi {
            End::Closed(h) => v <= h,
            End::Open(h) => v < h,
        };
        v.is_finite() && lo && hi
    }

    /// "a number of metres in (0, 5]".
    pub fn describe(&self) -> String {
        let mut s = String::from("a number");
        if !self.unit.is_empty() {
            let _ = write!(s, " of {}", self.unit);
        }
        let (l, lo) = match self.lo {
            End::Closed(l) => ('[', l),
            End::Open(l) => ('(', l),
        };
        let (h, hi) = match self.hi {
            End::Closed(h) => (']', h),
            End::Open(h) => (')', h),
        };
        let _ = write!(s, " in {l}{}, {}{h}", num(lo), num(hi));
        if !self.why.is_empty() {
            let _ = write!(s, " ({})", self.why);
        }
        s
    }
}

/// A number as people write it (no `1e0`, no trailing `.0` noise).
pub fn num(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf".into() } else { "-inf".into() }
    } else if v == v.trunc() && v.abs() < 1e15 {
        format!("{v:.0}")
    } else if (1e-4..1e9).contains(&v.abs()) {
        let s = format!("{v:.6}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:e}")
    }
}

/// Walks a scenario, gathering what is wrong by path.
#[derive(Debug, Default)]
pub struct Checker {
    path: Vec<String>,
    /// What failed, in the order found.
    pub errors: Vec<FieldError>,
}

impl Checker {
    /// The path of `field` below where the walk stands.
    pub fn path(&self, field: &str) -> String {
        let mut p = String::new();
        for part in self
            .path
            .iter()
            .map(String::as_str)
            .chain(Some(field).filter(|f| !f.is_empty()))
        {
            if !p.is_empty() && !part.starts_with('[') {
                p.push('.');
            }
            p.push_str(part);
        }
        p
    }

    /// Runs `f` one level down, at `field` (a key, or `[i]`).
    pub fn at<R>(&mut self, field: impl Into<String>, f: impl FnOnce(&mut Self) -> R) -> R {
        self.path.push(field.into());
        let r = f(self);
        self.path.pop();
        r
    }

    /// Notes that `field` is wrong.
    pub fn fail(&mut self, field: &str, message: impl Into<String>) {
        let path = self.path(field);
        self.errors.push(FieldError::new(path, message));
    }

    /// Checks that `v` is a `q`; returns whether it is.
    pub fn num(&mut self, field: &str, v: f64, q: Quantity) -> bool {
        if q.admits(v) {
            return true;
        }
        self.fail(field, format!("must be {}, not {}", q.describe(), num(v)));
        false
    }

    /// Checks both coordinates of a point written `[x, y]`.
    pub fn pair(&mut self, field: &str, v: [f64; 2], q: Quantity) -> bool {
        let a = self.at(field, |c| c.num("[0]", v[0], q));
        let b = self.at(field, |c| c.num("[1]", v[1], q));
        a && b
    }

    /// Checks a whole number against `lo..=hi`; returns whether it lies there.
    pub fn int(&mut self, field: &str, v: u64, lo: u64, hi: u64, why: &str) -> bool {
        if (lo..=hi).contains(&v) {
            return true;
        }
        let why = if why.is_empty() {
            String::new()
        } else {
            format!(" ({why})")
        };
        self.fail(
            field,
            format!("must be a whole number from {lo} to {hi}{why}, not {v}"),
        );
        false
    }

    /// Whether nothing has failed yet.
    pub fn ok(&self) -> bool {
        self.errors.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_range_admits_nan_or_infinity() {
        let everything = Quantity::closed(f64::MIN, f64::MAX, "");
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(!everything.admits(v));
        }
        assert!(everything.admits(0.0) && everything.admits(f64::MAX));
    }

    #[test]
    fn paths_and_messages_read_as_written() {
        let mut c = Checker::default();
        c.at("robots", |c| {
            c.at("[2]", |c| {
                c.at("start", |c| {
                    c.num("x", f64::NAN, Quantity::closed(-1.0, 1.0, "metres"))
                })
            })
        });
        let e = &c.errors[0];
        assert_eq!(e.path, "robots[2].start.x");
        assert_eq!(e.message, "must be a number of metres in [-1, 1], not nan");
        assert_eq!(num(0.25), "0.25");
        assert_eq!(num(1e300), "1e300");
    }
}
