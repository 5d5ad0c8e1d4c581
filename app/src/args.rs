//! The ranges of the command line's numeric options. clap runs these on the raw text, so a value
//! out of range is a usage error that names the option (`error: invalid value '0' for
//! '--runs <RUNS>': ...`) before any work starts, and the commands behind them never see NaN, an
//! infinity, a zero where they divide, or a size that would ask for terabytes.

use std::ops::RangeInclusive;

use clap::builder::{RangedU64ValueParser, TypedValueParser};

/// A real number in `range`; NaN and the infinities are refused whatever the range.
fn real(text: &str, range: RangeInclusive<f64>) -> Result<f64, String> {
    let value: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("'{text}' is not a number"))?;
    if !value.is_finite() {
        return Err(format!("'{text}' is not a finite number"));
    }
    if !range.contains(&value) {
        return Err(format!(
            "{value} is not from {} to {}",
            range.start(),
            range.end()
        ));
    }
    Ok(value)
}

/// The largest length any option takes, in millimetres: ten metres is bigger than any cell.
const LONGEST_MM: f64 = 10_000.0;

/// A length or distance in millimetres, above zero.
pub fn millimetres(text: &str) -> Result<f64, String> {
    real(text, f64::MIN_POSITIVE..=LONGEST_MM)
}

/// A length in millimetres that may be zero (a margin, a tolerance).
pub fn millimetres_or_zero(text: &str) -> Result<f64, String> {
    real(text, 0.0..=LONGEST_MM)
}

/// As [`millimetres_or_zero`], for the options held as `f32`.
pub fn millimetres_or_zero_f32(text: &str) -> Result<f32, String> {
    real(text, 0.0..=LONGEST_MM).map(|v| v as f32)
}

/// A share of something, from 0 to 1.
pub fn fraction(text: &str) -> Result<f64, String> {
    real(text, 0.0..=1.0)
}

/// As [`fraction`], for the options held as `f32`.
pub fn fraction_f32(text: &str) -> Result<f32, String> {
    real(text, 0.0..=1.0).map(|v| v as f32)
}

/// An angle in degrees, from 0 to 180.
pub fn degrees(text: &str) -> Result<f64, String> {
    real(text, 0.0..=180.0)
}

/// A multiplier of the robot's step durations: 0 runs as fast as the twin computes, and a
/// thousand times a real arm's pace is slower than anyone waits for.
pub fn time_scale(text: &str) -> Result<f64, String> {
    real(text, 0.0..=1000.0)
}

/// Millimetres per unit of a 16-bit depth image: a micrometre to a metre.
pub fn depth_scale(text: &str) -> Result<f64, String> {
    real(text, 0.001..=1000.0)
}

/// A whole number of things that must be at least one: scenes, runs, samples, submissions.
pub fn count() -> impl TypedValueParser<Value = usize> {
    RangedU64ValueParser::<usize>::new().range(1..=100_000_000)
}

/// Objects in a generated scene: as many as its shelf holds visibly.
pub fn objects() -> impl TypedValueParser<Value = usize> {
    RangedU64ValueParser::<usize>::new().range(1..=cairn_core::synth::generate::MAX_OBJECTS as u64)
}

/// Concurrent clients or threads: one to a thousand.
pub fn clients() -> impl TypedValueParser<Value = usize> {
    RangedU64ValueParser::<usize>::new().range(1..=1000)
}

/// Attempts per request: one to a hundred.
pub fn attempts() -> impl TypedValueParser<Value = u32> {
    RangedU64ValueParser::<u32>::new().range(1..=100)
}

/// The side of a rendered image, pixels: 16 to 8192 (a 8192 x 8192 depth image is 256 MiB).
pub fn image_side() -> impl TypedValueParser<Value = u32> {
    RangedU64ValueParser::<u32>::new().range(16..=8192)
}

/// An odd count of runs, so that a majority always exists.
pub fn odd_count(text: &str) -> Result<usize, String> {
    let runs: usize = text
        .trim()
        .parse()
        .map_err(|_| format!("'{text}' is not a whole number"))?;
    if runs.is_multiple_of(2) || runs > 1001 {
        return Err(format!("{runs} is not an odd number from 1 to 1001"));
    }
    Ok(runs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reals_refuse_what_is_not_a_finite_number_in_range() {
        for bad in ["NaN", "nan", "inf", "-inf", "", "x", "1e400", "-1", "10001"] {
            assert!(millimetres(bad).is_err(), "{bad} accepted");
        }
        assert!(
            millimetres("0").is_err(),
            "a zero length divides by zero downstream"
        );
        assert_eq!(millimetres_or_zero("0"), Ok(0.0));
        assert_eq!(millimetres(" 12.5 "), Ok(12.5));
        assert_eq!(fraction("1"), Ok(1.0));
        assert!(fraction("1.0001").is_err());
        assert_eq!(odd_count("5"), Ok(5));
        assert!(odd_count("4").is_err() && odd_count("0").is_err() && odd_count("-1").is_err());
    }
}
