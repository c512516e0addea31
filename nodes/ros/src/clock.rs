//! The time a node of the suite runs on: the wall clock, or, with
//! `use_sim_time` (as rclcpp / rclpy honour it), the simulated time on
//! /clock. Control loops tick on it, stamps come from it, freshness is
//! judged on it, so a simulator running faster (or slower) than real time
//! drives the whole suite at its pace.

use std::time::Duration;

use futures::StreamExt;
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::rosgraph_msgs::Clock;
use tokio::sync::watch;

use crate::names::topics;
use crate::node::{RosError, SuiteNode};
use crate::qos;
use crate::shutdown::ShutdownSignal;

/// Nanoseconds since the Unix epoch on the wall clock (0 before it).
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

#[derive(Clone)]
pub enum SuiteClock {
    Wall,
    /// The latest /clock in nanoseconds (None before the first).
    Sim(watch::Receiver<Option<i64>>),
}

impl SuiteClock {
    /// Wall time, or /clock when `use_sim_time` (subscribed on `node`; the
    /// reader ends at `shutdown`).
    pub fn new(
        node: &mut SuiteNode,
        use_sim_time: bool,
        shutdown: &ShutdownSignal,
    ) -> Result<Self, RosError> {
        if !use_sim_time {
            return Ok(Self::Wall);
        }
        // rclcpp's /clock subscription: best effort reads any publisher.
        let clock = node.subscription::<Clock>(topics::CLOCK, qos::sensor_data_qos())?;
        let (tx, rx) = watch::channel(None);
        let shutdown = shutdown.clone();
        tokio::spawn(async move {
            let stream = clock.async_stream();
            futures::pin_mut!(stream);
            loop {
                tokio::select! {
                    _ = shutdown.requested() => break,
                    Some(m) = stream.next() => match m {
                        // Time runs forward only: a stale sample is dropped.
                        Ok((c, _)) => {
                            let ns = c.clock.as_nanos();
                            tx.send_if_modified(|t| {
                                let newer = t.is_none_or(|old| ns > old);
                                if newer {
                                    *t = Some(ns);
                                }
                                newer
                            });
                        }
                        Err(e) => log::warn!("/clock unreadable: {e:?}"),
                    },
                }
            }
        });
        Ok(Self::Sim(rx))
    }

    pub fn is_sim(&self) -> bool {
        matches!(self, Self::Sim(_))
    }

    /// Now; on sim time before the first /clock, time zero (as rclcpp).
    pub fn now(&self) -> Time {
        match self {
            Self::Wall => Time::now(),
            Self::Sim(rx) => Time::from_nanos(rx.borrow().unwrap_or(0)),
        }
    }

    /// Waits until the clock has reached `t` (sim time: until /clock says so).
    pub async fn sleep_until(&self, t: Time) {
        match self {
            Self::Wall => {
                let wait = t.as_nanos() - Time::now().as_nanos();
                if wait > 0 {
                    tokio::time::sleep(Duration::from_nanos(wait as u64)).await;
                }
            }
            Self::Sim(rx) => {
                let mut rx = rx.clone();
                // An error: the reader ended (shutdown); stop waiting.
                let _ = rx
                    .wait_for(|now| now.is_some_and(|n| n >= t.as_nanos()))
                    .await;
            }
        }
    }

    /// Ticks every `period` on this clock; a late tick delays the next
    /// rather than bunching (tokio's MissedTickBehavior::Delay).
    pub fn ticker(&self, period: Duration) -> Ticker {
        Ticker {
            clock: self.clone(),
            period: period.as_nanos() as i64,
            next: None,
        }
    }
}

pub struct Ticker {
    clock: SuiteClock,
    period: i64,
    next: Option<i64>,
}

impl Ticker {
    /// The next tick's time (the first tick is at once; on sim time, at the
    /// first /clock).
    pub async fn tick(&mut self) -> Time {
        if let Some(next) = self.next {
            self.clock.sleep_until(Time::from_nanos(next)).await;
        } else if let SuiteClock::Sim(rx) = &self.clock {
            let _ = rx.clone().wait_for(|t| t.is_some()).await;
        }
        let now = self.clock.now().as_nanos();
        self.next = Some(match self.next {
            Some(n) if n + self.period > now => n + self.period,
            _ => now + self.period,
        });
        Time::from_nanos(now)
    }
}
