//! SIGINT / SIGTERM as a value every task of a node can wait on.

use tokio::sync::watch;

/// Becomes "requested" once on SIGINT, SIGTERM or [`ShutdownSignal::request`].
#[derive(Clone, Debug)]
pub struct ShutdownSignal {
    tx: std::sync::Arc<watch::Sender<bool>>,
    rx: watch::Receiver<bool>,
}

impl Default for ShutdownSignal {
    fn default() -> Self {
        Self::new()
    }
}

impl ShutdownSignal {
    /// A signal that only [`ShutdownSignal::request`] triggers.
    pub fn new() -> Self {
        let (tx, rx) = watch::channel(false);
        Self {
            tx: std::sync::Arc::new(tx),
            rx,
        }
    }

    /// A signal that SIGINT and SIGTERM also trigger. Must be called inside
    /// a tokio runtime.
    pub fn from_os_signals() -> std::io::Result<Self> {
        use tokio::signal::unix::{signal, SignalKind};
        let signal_ = Self::new();
        let mut sigint = signal(SignalKind::interrupt())?;
        let mut sigterm = signal(SignalKind::terminate())?;
        let trigger = signal_.clone();
        tokio::spawn(async move {
            tokio::select! {
                _ = sigint.recv() => log::info!("SIGINT: shutting down"),
                _ = sigterm.recv() => log::info!("SIGTERM: shutting down"),
            }
            trigger.request();
        });
        Ok(signal_)
    }

    pub fn request(&self) {
        self.tx.send_replace(true);
    }

    pub fn is_requested(&self) -> bool {
        *self.rx.borrow()
    }

    /// Resolves once shutdown is requested (at once if it already was).
    pub async fn requested(&self) {
        let mut rx = self.rx.clone();
        // An error means every sender is gone, which cannot happen while
        // `self` holds one; treat it as a request anyway.
        let _ = rx.wait_for(|requested| *requested).await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn request_wakes_every_clone() {
        let signal = ShutdownSignal::new();
        let waiter = signal.clone();
        let task = tokio::spawn(async move { waiter.requested().await });
        assert!(!signal.is_requested());
        signal.request();
        tokio::time::timeout(std::time::Duration::from_secs(2), task)
            .await
            .unwrap()
            .unwrap();
        assert!(signal.is_requested());
        signal.requested().await; // already requested: returns at once
    }
}
