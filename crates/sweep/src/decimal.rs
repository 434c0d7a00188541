//! Exact decimal arithmetic for grid ranges, so `{ from = 0.80, to = 0.90, step = 0.01 }` gives
//! exactly the eleven numbers a person would type, never 0.8200000000000001 (hyperfine's
//! `range_step.rs` makes the same point).
//!
//! A TOML float arrives as an `f64`; its shortest round-trip text (what `{:e}` prints) is the
//! literal the person wrote whenever that literal has at most 15 significant digits, so the
//! decimal is recovered from it. Values are `mantissa · 10^exponent` with an `i128` mantissa;
//! every operation is checked and reports overflow instead of wrapping.

use std::cmp::Ordering;
use std::fmt;

/// An exact decimal `mantissa · 10^exponent`, kept normalized (no trailing zeros in the mantissa).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Decimal {
    mantissa: i128,
    exponent: i32,
}

/// Exponents beyond this are refused: no scene value needs them, and aligning two such numbers
/// would overflow the mantissa anyway.
const MAX_EXPONENT: i32 = 400;

impl Decimal {
    /// Zero.
    pub const ZERO: Decimal = Decimal {
        mantissa: 0,
        exponent: 0,
    };

    /// Builds `mantissa · 10^exponent`, normalized.
    pub fn new(mantissa: i128, exponent: i32) -> Decimal {
        let mut d = Decimal { mantissa, exponent };
        d.normalize();
        d
    }

    fn normalize(&mut self) {
        if self.mantissa == 0 {
            self.exponent = 0;
            return;
        }
        while self.mantissa % 10 == 0 {
            self.mantissa /= 10;
            self.exponent += 1;
        }
    }

    /// Parses decimal text such as `0.8424`, `-3`, `1e-4`, `2.5E+3`.
    pub fn parse(text: &str) -> Option<Decimal> {
        let text = text.trim();
        let (num, exp) = match text.find(['e', 'E']) {
            Some(i) => (&text[..i], text[i + 1..].parse::<i32>().ok()?),
            None => (text, 0),
        };
        let (neg, num) = match num.strip_prefix('-') {
            Some(rest) => (true, rest),
            None => (false, num.strip_prefix('+').unwrap_or(num)),
        };
        let (int, frac) = match num.split_once('.') {
            Some((i, f)) => (i, f),
            None => (num, ""),
        };
        if int.is_empty() && frac.is_empty() {
            return None;
        }
        if !int.bytes().chain(frac.bytes()).all(|b| b.is_ascii_digit()) {
            return None;
        }
        let digits = format!("{int}{frac}");
        let digits = digits.trim_start_matches('0');
        if digits.len() > 36 {
            return None;
        }
        let mut mantissa: i128 = if digits.is_empty() {
            0
        } else {
            digits.parse().ok()?
        };
        if neg {
            mantissa = -mantissa;
        }
        let exponent = exp.checked_sub(i32::try_from(frac.len()).ok()?)?;
        if exponent.abs() > MAX_EXPONENT {
            return None;
        }
        Some(Decimal::new(mantissa, exponent))
    }

    /// The decimal a person wrote to get this `f64` (its shortest round-trip text); `None` for
    /// NaN and infinities.
    pub fn from_f64(x: f64) -> Option<Decimal> {
        if !x.is_finite() {
            return None;
        }
        Decimal::parse(&format!("{x:e}"))
    }

    /// From an integer.
    pub fn from_i64(x: i64) -> Decimal {
        Decimal::new(i128::from(x), 0)
    }

    /// The nearest `f64` (correctly rounded by the standard library's parser).
    pub fn to_f64(self) -> f64 {
        format!("{}e{}", self.mantissa, self.exponent)
            .parse()
            .expect("decimal text parses as f64")
    }

    /// The value as an integer, when it is one and fits.
    pub fn to_i64(self) -> Option<i64> {
        if self.exponent < 0 {
            return None;
        }
        let scale = 10i128.checked_pow(u32::try_from(self.exponent).ok()?)?;
        i64::try_from(self.mantissa.checked_mul(scale)?).ok()
    }

    /// Whether the value is > 0.
    pub fn is_positive(self) -> bool {
        self.mantissa > 0
    }

    /// Both mantissas at the smaller exponent, or `None` if that overflows.
    fn aligned(self, other: Decimal) -> Option<(i128, i128, i32)> {
        let e = self.exponent.min(other.exponent);
        let scale = |d: Decimal| -> Option<i128> {
            let shift = u32::try_from(d.exponent - e).ok()?;
            d.mantissa.checked_mul(10i128.checked_pow(shift)?)
        };
        Some((scale(self)?, scale(other)?, e))
    }

    /// `self + other`, or `None` on overflow.
    pub fn checked_add(self, other: Decimal) -> Option<Decimal> {
        let (a, b, e) = self.aligned(other)?;
        Some(Decimal::new(a.checked_add(b)?, e))
    }

    /// `self · 10^k`, or `None` when the exponent leaves the supported range.
    pub fn shift(self, k: i32) -> Option<Decimal> {
        let exponent = self.exponent.checked_add(k)?;
        (exponent.abs() <= MAX_EXPONENT).then_some(Decimal {
            mantissa: self.mantissa,
            exponent,
        })
    }

    /// Number of steps `n` with `from + n·step ≤ to` plus one (the count of an inclusive
    /// arithmetic range), or `None` on overflow. `step` must be positive.
    pub fn range_count(from: Decimal, to: Decimal, step: Decimal) -> Option<u128> {
        if from > to {
            return Some(0);
        }
        let span = to.checked_add(Decimal::new(-from.mantissa, from.exponent))?;
        let (span, s, _) = span.aligned(step)?;
        // span and s share one exponent, so their integer quotient is the number of whole steps.
        let whole = span.checked_div(s)?;
        u128::try_from(whole).ok()?.checked_add(1)
    }

    /// `self · n`, or `None` on overflow.
    pub fn checked_mul_int(self, n: u128) -> Option<Decimal> {
        let n = i128::try_from(n).ok()?;
        Some(Decimal::new(self.mantissa.checked_mul(n)?, self.exponent))
    }
}

impl PartialOrd for Decimal {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Decimal {
    fn cmp(&self, other: &Self) -> Ordering {
        match self.aligned(*other) {
            Some((a, b, _)) => a.cmp(&b),
            // Alignment only overflows for wildly different magnitudes: compare as floats then.
            None => self
                .to_f64()
                .partial_cmp(&other.to_f64())
                .unwrap_or(Ordering::Equal),
        }
    }
}

impl fmt::Display for Decimal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}e{}", self.mantissa, self.exponent)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_round_trips() {
        for (text, x) in [
            ("0.8424", 0.8424),
            ("1e-4", 1e-4),
            ("-2.50", -2.5),
            ("75", 75.0),
            ("0", 0.0),
            ("3.162E-6", 3.162e-6),
        ] {
            assert_eq!(Decimal::parse(text).unwrap().to_f64(), x, "{text}");
            assert_eq!(Decimal::from_f64(x).unwrap().to_f64(), x);
        }
        for bad in ["", ".", "1e", "abc", "1.2.3", "--1", "1e9999"] {
            assert!(Decimal::parse(bad).is_none(), "{bad}");
        }
        assert!(Decimal::from_f64(f64::NAN).is_none());
    }

    #[test]
    fn tenth_steps_do_not_drift() {
        let from = Decimal::from_f64(0.8).unwrap();
        let to = Decimal::from_f64(0.9).unwrap();
        let step = Decimal::from_f64(0.01).unwrap();
        assert_eq!(Decimal::range_count(from, to, step), Some(11));
        let v: Vec<f64> = (0..11)
            .map(|i| {
                from.checked_add(step.checked_mul_int(i).unwrap())
                    .unwrap()
                    .to_f64()
            })
            .collect();
        assert_eq!(v[2], 0.82);
        assert_eq!(v[10], 0.9);
    }

    #[test]
    fn overflow_is_reported() {
        let tiny = Decimal::parse("1e-300").unwrap();
        let huge = Decimal::parse("1e300").unwrap();
        assert_eq!(Decimal::range_count(tiny, huge, tiny), None);
    }
}
