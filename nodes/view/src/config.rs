//! The view's section of config/view.yaml.

use std::path::Path;

use scoop_core::config::{check_range, load_yaml_section, ConfigError, Validate};
use serde::Deserialize;

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewConfig {
    /// Address the WebSocket server binds (localhost unless asked).
    pub host: String,
    /// 0: any free port.
    pub port: u16,
    /// Scoop tip poses and transforms forwarded at most this often (Hz).
    pub tip_hz: f64,
    /// Jobs the view's thread may hold; beyond, new ones are dropped.
    pub queue: usize,
}

impl ViewConfig {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        load_yaml_section(path, "view")
    }
}

impl Validate for ViewConfig {
    fn validate(&self, s: &str) -> Result<(), ConfigError> {
        if self.host.trim().is_empty() {
            return Err(ConfigError::invalid(
                s,
                "host",
                &self.host,
                "must name an address",
            ));
        }
        check_range(s, "tip_hz", self.tip_hz, 0.1, 1000.0)?;
        if self.queue == 0 || self.queue > 100_000 {
            return Err(ConfigError::invalid(
                s,
                "queue",
                self.queue,
                "must be within [1, 100000]",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/view.yaml")
    }

    #[test]
    fn the_shipped_file_loads() {
        let c = ViewConfig::load(&shipped()).unwrap();
        assert_eq!(c.host, "127.0.0.1");
        assert!(c.tip_hz > 0.0 && c.queue > 0);
    }

    #[test]
    fn bad_values_are_named() {
        let dir = std::env::temp_dir().join(format!("scoop_view_config_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (text, field) in [
            (
                "view: {host: 127.0.0.1, port: 1, tip_hz: 0.0, queue: 4}",
                "tip_hz",
            ),
            ("view: {host: '', port: 1, tip_hz: 5.0, queue: 4}", "host"),
            ("view: {host: a, port: 1, tip_hz: 5.0, queue: 0}", "queue"),
            (
                "view: {host: a, port: 1, tip_hz: 5.0, queue: 4, colour: red}",
                "colour",
            ),
        ] {
            let path = dir.join("view.yaml");
            std::fs::write(&path, text).unwrap();
            let e = ViewConfig::load(&path).unwrap_err().to_string();
            assert!(e.contains(field), "{text}: {e}");
        }
    }
}
