//! builtin_interfaces: time stamps and durations.

use serde::{Deserialize, Serialize};

const NANOS_PER_SEC: i64 = 1_000_000_000;

/// builtin_interfaces/msg/Time: seconds and nanoseconds since the epoch
/// (of the clock in use: wall clock, or /clock in simulation).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}
crate::ros_message!(Time, "builtin_interfaces", "Time");

impl Time {
    /// From nanoseconds since the epoch; saturates outside the i32 seconds range.
    pub fn from_nanos(nanos: i64) -> Self {
        let (sec, nanosec) = split_nanos(nanos);
        Self { sec, nanosec }
    }

    pub fn as_nanos(&self) -> i64 {
        self.sec as i64 * NANOS_PER_SEC + self.nanosec as i64
    }

    /// The current wall-clock time.
    pub fn now() -> Self {
        let since_epoch = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        Self::from_nanos(i64::try_from(since_epoch.as_nanos()).unwrap_or(i64::MAX))
    }
}

/// builtin_interfaces/msg/Duration.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}
crate::ros_message!(Duration, "builtin_interfaces", "Duration");

impl Duration {
    pub fn from_nanos(nanos: i64) -> Self {
        let (sec, nanosec) = split_nanos(nanos);
        Self { sec, nanosec }
    }

    /// From seconds; non-finite input gives zero.
    pub fn from_secs_f64(secs: f64) -> Self {
        if !secs.is_finite() {
            return Self::default();
        }
        Self::from_nanos((secs * 1e9).round() as i64)
    }

    pub fn as_nanos(&self) -> i64 {
        self.sec as i64 * NANOS_PER_SEC + self.nanosec as i64
    }

    pub fn as_secs_f64(&self) -> f64 {
        self.as_nanos() as f64 * 1e-9
    }
}

/// Splits into (sec, nanosec) with 0 <= nanosec < 1e9, as ROS requires for
/// negative times too, saturating at the i32 seconds range.
fn split_nanos(nanos: i64) -> (i32, u32) {
    let sec = nanos.div_euclid(NANOS_PER_SEC);
    let nanosec = nanos.rem_euclid(NANOS_PER_SEC) as u32;
    match i32::try_from(sec) {
        Ok(sec) => (sec, nanosec),
        Err(_) if sec < 0 => (i32::MIN, 0),
        Err(_) => (i32::MAX, 999_999_999),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_nanos_keep_nanosec_in_range() {
        let t = Time::from_nanos(-1);
        assert_eq!((t.sec, t.nanosec), (-1, 999_999_999));
        assert_eq!(t.as_nanos(), -1);
    }

    #[test]
    fn duration_round_trips_seconds() {
        let d = Duration::from_secs_f64(2.25);
        assert_eq!((d.sec, d.nanosec), (2, 250_000_000));
        assert_eq!(d.as_secs_f64(), 2.25);
        assert_eq!(Duration::from_secs_f64(f64::NAN), Duration::default());
    }

    #[test]
    fn out_of_range_saturates() {
        assert_eq!(Time::from_nanos(i64::MAX).sec, i32::MAX);
        assert_eq!(Time::from_nanos(i64::MIN).sec, i32::MIN);
    }
}
