//! The launch description: what runs, at which rates, with which rover, terrain and controller.
//!
//! `launch.toml` is parsed once into [`LaunchConfig`] (typed, every key defaulted, unknown keys
//! rejected), `--set dotted.key=value` overrides are applied on top, and [`LaunchConfig::validate`]
//! checks every range. Errors name the file and the key (and the line, where TOML gives one).
//!
//! ```no_run
//! let cfg = rover_config::load(std::path::Path::new("launch.toml"), &["stack.seed=7".into()])?;
//! assert_eq!(cfg.stack.seed, 7);
//! # Ok::<(), rover_config::ConfigError>(())
//! ```

mod error;
pub mod input;
mod overrides;
mod schema;
mod seed;

pub use error::ConfigError;
pub use overrides::apply_override;
pub use schema::*;

use std::path::Path;

/// Reads, overrides and validates a launch file.
pub fn load(path: &Path, overrides: &[String]) -> Result<LaunchConfig, ConfigError> {
    let text =
        input::read_text(path, input::MAX_TEXT_BYTES).map_err(|error| ConfigError::Read {
            file: path.display().to_string(),
            error,
        })?;
    from_str(&text, &path.display().to_string(), overrides)
}

/// Parses launch text (named `origin` in errors), applies overrides, validates. An error names
/// the file for the file's own text and values, and only the one override at fault for an
/// override (malformed, an unknown key, a wrong type, a value out of range).
pub fn from_str(
    text: &str,
    origin: &str,
    overrides: &[String],
) -> Result<LaunchConfig, ConfigError> {
    let parse_err = |e: toml::de::Error| ConfigError::Parse {
        file: origin.to_string(),
        message: e.to_string(),
    };
    // Deserialising the text itself first gives errors with line numbers for the file's own keys.
    let file_cfg: LaunchConfig = toml::from_str(text).map_err(parse_err)?;
    if overrides.is_empty() {
        file_cfg
            .validate()
            .map_err(|schema::InvalidKey { key, message }| ConfigError::Invalid {
                file: origin.to_string(),
                key,
                message,
            })?;
        return Ok(file_cfg);
    }
    let table: toml::Table = toml::from_str(text).map_err(parse_err)?;
    let cfg = overrides::apply_all(&table, overrides)?;
    match cfg.validate() {
        Ok(()) => Ok(cfg),
        Err(bad) => Err(overrides::blame(&table, overrides, origin, &file_cfg, bad)),
    }
}

#[cfg(test)]
mod tests;
