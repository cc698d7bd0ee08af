//! The one error type of the core. Every variant names the offending argument and its
//! value, and says what is allowed, so that a caller can fix the call without reading
//! the source. A call that returns an error leaves the controller's state as it was.

use thiserror::Error;

/// Errors returned by the progauto core.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// A number that must be finite was NaN or infinite.
    #[error("`{argument}` must be finite, got {value} at index {index}")]
    NonFinite {
        argument: &'static str,
        index: usize,
        value: f64,
    },
    /// A number beyond the magnitude a measurement can have.
    #[error("`{argument}` must be within +-{limit:e}, got {value} at index {index}")]
    OutOfRange {
        argument: &'static str,
        index: usize,
        value: f64,
        limit: f64,
    },
    /// The time step is outside (0, 0.1] s.
    #[error("`dt` must be in (0, 0.1] s, got {dt}")]
    InvalidDt { dt: f64 },
    /// A unit quaternion whose norm is off by more than 1e-6.
    #[error(
        "`{argument}` must be a unit quaternion [w, x, y, z] (|norm - 1| <= 1e-6), got norm {norm}"
    )]
    NonUnitQuaternion { argument: &'static str, norm: f64 },
    /// A matrix that must be symmetric positive definite is not.
    #[error("`{argument}` must be symmetric positive definite: {reason}")]
    NotSpd {
        argument: &'static str,
        reason: String,
    },
    /// A parameter is outside its allowed range.
    #[error("parameter `{name}` = {value} is invalid: must be {allowed}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        allowed: &'static str,
    },
    /// A demonstration with too few samples.
    #[error("demonstration has {samples} samples, at least {min} are needed")]
    DemoTooShort { samples: usize, min: usize },
    /// Demonstration timestamps must increase strictly.
    #[error("demonstration timestamps must increase strictly: t[{index}] = {value} after t[{prev_index}] = {previous}")]
    NonIncreasingTime {
        index: usize,
        prev_index: usize,
        previous: f64,
        value: f64,
    },
    /// Arrays that must have equal lengths do not.
    #[error("`{argument}` has length {got}, expected {expected}")]
    LengthMismatch {
        argument: &'static str,
        got: usize,
        expected: usize,
    },
    /// A teaching call that is not allowed in the supervisor's current state.
    #[error("`{call}` is not allowed in state {state}: {hint}")]
    InvalidState {
        call: &'static str,
        state: &'static str,
        hint: &'static str,
    },
    /// The preallocated demonstration buffer is full.
    #[error("the demonstration buffer is full ({capacity} samples, parameter `recording_capacity`): call discard() and demonstrate a shorter segment, or raise the capacity")]
    RecordingFull { capacity: usize },
    /// A segment index that does not exist in the skill.
    #[error("segment index {index} out of range: the skill has {count} segments")]
    SegmentOutOfRange { index: usize, count: usize },
    /// A skill file could not be read.
    #[error("skill file is invalid: {reason}")]
    SkillFormat { reason: String },
}

/// Result alias of the core.
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that every element of `values` is finite.
pub fn check_finite(argument: &'static str, values: &[f64]) -> Result<()> {
    for (index, &value) in values.iter().enumerate() {
        if !value.is_finite() {
            return Err(Error::NonFinite {
                argument,
                index,
                value,
            });
        }
    }
    Ok(())
}

/// Checks that `dt` is a usable control period.
pub fn check_dt(dt: f64) -> Result<()> {
    if !(dt > 0.0 && dt <= 0.1) {
        return Err(Error::InvalidDt { dt });
    }
    Ok(())
}
