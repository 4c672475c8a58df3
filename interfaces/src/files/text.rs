//! The run files' number text: the bytes of Rust's `{}` for an `f64` or an integer,
//! made without the formatting machinery.
//!
//! This module owns how a number becomes text in the CSV files (telemetry.csv,
//! estimate.csv, reference.csv, timing.csv). The contract stays `{}`: for an `f64` the
//! shortest digits that parse back to the same bits, in fixed notation (never an
//! exponent), `-0` for negative zero, `NaN`, `inf` and `-inf`; for an integer its
//! decimal digits.
//!
//! Why not `write!`: std finds the shortest digits with Grisu and falls back to
//! Dragon4 when Grisu cannot decide, which the 16-17 digit values of a trajectory
//! often need, and the plant formats its row inside the lockstep cycle. The `zmij`
//! crate (dtolnay's port of Zverovich's Żmij, in the lock file already through
//! serde_json) finds the same shortest digits several times faster (BENCHMARKS.md has
//! the figures); it writes an integral value
//! as `1.0` and far magnitudes as `1.5e-8`, which [`push_f64`] lays out as `{}` does.
//! The two agree on the digits but for one choice: when the value lies exactly halfway
//! between two shortest candidates, zmij rounds to the even one and std up. Only a
//! value whose exact decimal expansion is short can be halfway (`may_tie`); those
//! few (none in a trajectory but magnitudes above 2^53) go through `write!`.
//! Integers go through `itoa` (also in the lock file). The differential tests below
//! hold every byte to `format!`.
//!
//! ```
//! use interfaces::files::text::{push_f64, push_int};
//! let mut line = String::new();
//! push_f64(&mut line, 1.5e-8);
//! line.push(',');
//! push_f64(&mut line, -0.0);
//! line.push(',');
//! push_int(&mut line, 30_000u64);
//! assert_eq!(line, format!("{},{},{}", 1.5e-8, -0.0, 30_000u64));
//! assert_eq!(line, "0.000000015,-0,30000");
//! ```

use core::fmt::Write as _;
use std::string::String;

/// Appends `v` exactly as `write!(out, "{v}")` would.
pub fn push_f64(out: &mut String, v: f64) {
    if !v.is_finite() {
        out.push_str(if v.is_nan() {
            "NaN"
        } else if v > 0.0 {
            "inf"
        } else {
            "-inf"
        });
        return;
    }
    if may_tie(v) {
        let _ = write!(out, "{v}");
        return;
    }
    let mut buf = zmij::Buffer::new();
    let s = buf.format_finite(v);
    // A byte search: `str::find` with a char pattern costs more than the ~20 bytes.
    let Some(e) = s.bytes().rposition(|b| b == b'e') else {
        // Fixed notation already; `{}` writes an integral value without ".0" (the
        // shortest digits never end in a zero after the point otherwise).
        out.push_str(s.strip_suffix(".0").unwrap_or(s));
        return;
    };
    let (neg, mantissa) = match s[..e].strip_prefix('-') {
        Some(m) => (true, m),
        None => (false, &s[..e]),
    };
    let (Ok(exp), Some(first)) = (s[e + 1..].parse::<i32>(), mantissa.get(..1)) else {
        // zmij always writes "d[.ddd]e<exp>"; should it not, std's own text is the contract.
        let _ = write!(out, "{v}");
        return;
    };
    if neg {
        out.push('-');
    }
    // "d" or "d.ddd": the digits are the first and everything after the point.
    let rest = mantissa.get(2..).unwrap_or("");
    let n = 1 + rest.len() as i32;
    // Digits before the decimal point in fixed notation.
    let point = exp + 1;
    if point <= 0 {
        out.push_str("0.");
        push_zeros(out, -point);
        out.push_str(first);
        out.push_str(rest);
    } else if point >= n {
        out.push_str(first);
        out.push_str(rest);
        push_zeros(out, point - n);
    } else {
        // 0 < point < n here, so the split falls inside `rest`.
        let split = (point - 1) as usize;
        out.push_str(first);
        out.push_str(&rest[..split]);
        out.push('.');
        out.push_str(&rest[split..]);
    }
}

/// True when the exact value of `v` (finite) could lie halfway between two candidates
/// of its shortest text: its exact decimal expansion has at most 18 significant digits
/// (a shortest text has at most 17, and a tie is that text and one digit 5 more),
/// unless it is an integer below 2^53, whose shortest text is all its digits.
fn may_tie(v: f64) -> bool {
    const TWO_53: f64 = 9_007_199_254_740_992.0;
    let a = v.abs();
    if a >= TWO_53 {
        return true;
    }
    if a.fract() == 0.0 {
        return false;
    }
    // a = m 2^e with m odd and e < 0, so its expansion is the digits of m 5^-e.
    let bits = a.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let frac = bits & ((1u64 << 52) - 1);
    let (m, e) = if biased == 0 {
        (frac, -1074)
    } else {
        (frac | 1u64 << 52, biased - 1075)
    };
    let tz = m.trailing_zeros();
    let (m, k) = (m >> tz, -(e + tz as i32));
    // 5^27 alone has 19 digits.
    k <= 26 && u128::from(m) * 5u128.pow(k as u32) < 10u128.pow(18)
}

/// Appends `,v` for each of `values` (the cells after a row's first), as [`push_f64`].
pub fn push_f64_cells(out: &mut String, values: impl IntoIterator<Item = f64>) {
    for v in values {
        out.push(',');
        push_f64(out, v);
    }
}

fn push_zeros(out: &mut String, n: i32) {
    out.extend(core::iter::repeat_n('0', n.max(0) as usize));
}

/// Appends `v` exactly as `write!(out, "{v}")` would.
pub fn push_int<I: itoa::Integer>(out: &mut String, v: I) {
    out.push_str(itoa::Buffer::new().format(v));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(v: f64) {
        let mut s = String::new();
        push_f64(&mut s, v);
        assert_eq!(s, format!("{v}"), "bits {:#018x}", v.to_bits());
    }

    /// Neighbours of `v` an ulp either side, and `v` itself, both signs.
    fn check_around(v: f64) {
        for w in [v, v.next_up(), v.next_down()] {
            check(w);
            check(-w);
        }
    }

    #[test]
    fn special_values_are_stds_text() {
        for v in [
            0.0,
            -0.0,
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            f64::EPSILON,
            5e-324,
            1.0,
            0.1,
            0.2212,
            0.7000003356462977,
            1e21,
            1e22,
            123456789012345680.0,
        ] {
            check(v);
        }
    }

    #[test]
    fn every_decade_and_its_neighbours_are_stds_text() {
        for k in -324..=308 {
            let v: f64 = format!("1e{k}").parse().unwrap();
            check_around(v);
            check_around(v * 1.5);
            check_around(v * 9.999999999999999);
        }
        for k in -1074..=1023 {
            check_around(2f64.powi(k));
        }
        for i in 0..20_000u64 {
            check_around(i as f64);
            check_around(i as f64 / 1000.0);
        }
    }

    /// xorshift64*: the same numbers on every machine.
    fn next(state: &mut u64) -> u64 {
        *state ^= *state >> 12;
        *state ^= *state << 25;
        *state ^= *state >> 27;
        state.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    #[test]
    fn random_bits_and_trajectory_like_values_are_stds_text() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..400_000 {
            check(f64::from_bits(next(&mut state)));
            // A run's magnitudes: 1e-12 .. 1e6, 17 significant digits.
            let m = (next(&mut state) >> 11) as f64 / (1u64 << 53) as f64;
            let k = (next(&mut state) % 19) as i32 - 12;
            check(m * 10f64.powi(k));
        }
    }

    /// Values with few fractional bits, the only ones that can tie: halves, quarters
    /// and eighths of large integers, and the ties a first version got wrong.
    #[test]
    fn values_that_can_tie_are_stds_text() {
        check(f64::from_bits(0x4315_50f7_dca7_0001));
        check(f64::from_bits(0x431e_3be3_3fa2_cd99));
        let mut state = 0x1234_5678_9abc_def1u64;
        for _ in 0..100_000 {
            let int = next(&mut state) >> (11 + next(&mut state) % 40);
            let frac = (next(&mut state) % 8) as f64 / 8.0;
            check_around(int as f64 + frac);
        }
        assert!(may_tie(f64::from_bits(0x4315_50f7_dca7_0001)));
        assert!(!may_tie(0.7000003356462977));
        assert!(!may_tie(12345.0));
    }

    #[test]
    fn integers_are_stds_text() {
        for v in [
            0u64,
            1,
            9,
            10,
            99,
            100,
            30_000,
            u64::from(u32::MAX),
            u64::MAX,
        ] {
            let mut s = String::new();
            push_int(&mut s, v);
            assert_eq!(s, format!("{v}"));
        }
        let mut s = String::new();
        push_int(&mut s, -42i32);
        push_int(&mut s, 7u8);
        assert_eq!(s, "-427");
    }
}
