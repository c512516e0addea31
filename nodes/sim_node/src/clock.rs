//! Simulated time: what /clock publishes and every stamp of the node
//! carries. It starts at the wall-clock time the node started (so tools
//! without use_sim_time still see sensible stamps) and advances one
//! control period per physics step; the node paces the steps to the
//! configured real-time factor.

use std::time::{Duration, Instant};

use scoop_msgs::builtin_interfaces::Time;

pub struct SimClock {
    epoch_ns: i64,
    /// s of simulated time since the start.
    elapsed: f64,
    /// s of simulated time per step.
    pub period: f64,
    real_time_factor: f64,
    /// Wall-clock instant simulated time `paced_from` was due.
    wall_base: Instant,
    paced_from: f64,
}

impl SimClock {
    pub fn new(start: Time, period: f64, real_time_factor: f64) -> Self {
        Self {
            epoch_ns: start.as_nanos(),
            elapsed: 0.0,
            period,
            real_time_factor,
            wall_base: Instant::now(),
            paced_from: 0.0,
        }
    }

    /// s of simulated time since the start.
    pub fn elapsed(&self) -> f64 {
        self.elapsed
    }

    pub fn now(&self) -> Time {
        Time::from_nanos(self.epoch_ns + (self.elapsed * 1e9).round() as i64)
    }

    pub fn advance(&mut self) {
        self.elapsed += self.period;
    }

    /// When the next step is due on the wall clock. A node that fell more
    /// than `max_lag` behind (the machine could not keep the pace) starts
    /// pacing afresh from now rather than racing to catch up; returns
    /// whether it did.
    pub fn next_deadline(&mut self, max_lag: Duration) -> (Instant, bool) {
        let due = self.wall_base
            + Duration::from_secs_f64(
                (self.elapsed + self.period - self.paced_from) / self.real_time_factor,
            );
        let now = Instant::now();
        if now > due + max_lag {
            self.wall_base = now;
            self.paced_from = self.elapsed + self.period;
            return (now, true);
        }
        (due, false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_advance_the_stamp_and_deadlines_follow_the_real_time_factor() {
        let mut c = SimClock::new(Time::from_nanos(1_000_000_000), 0.01, 5.0);
        let (first, rebased) = c.next_deadline(Duration::from_secs(1));
        assert!(!rebased);
        for _ in 0..100 {
            c.advance();
        }
        assert_eq!(c.now().as_nanos(), 2_000_000_000);
        let (later, _) = c.next_deadline(Duration::from_secs(1));
        // 100 steps of 10 ms at 5x: 0.2 s of wall clock.
        let gap = later.duration_since(first).as_secs_f64();
        assert!((gap - 0.2).abs() < 1e-6, "{gap}");
        // At 100x, 100 steps were due 10 ms after the start: 30 ms later
        // the clock is behind and paces afresh from now.
        let mut fast = SimClock::new(Time::from_nanos(0), 0.01, 100.0);
        for _ in 0..100 {
            fast.advance();
        }
        std::thread::sleep(Duration::from_millis(30));
        let (due, rebased) = fast.next_deadline(Duration::from_millis(5));
        assert!(rebased && due <= Instant::now());
        fast.advance();
        let (next, rebased) = fast.next_deadline(Duration::from_millis(5));
        let gap = next.duration_since(due).as_secs_f64();
        assert!(
            !rebased && (gap - 1e-4).abs() < 1e-9,
            "then one period at 100x: {gap}"
        );
    }
}
