//! Errors of the engine: configuration (bad scene or parameters) and run-time failures.

use thiserror::Error;

/// A scene or parameter problem found before the run starts. Every variant names the
/// field at fault and how to fix it.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    /// A value is out of its physical or numerical range.
    #[error("invalid `{field}` = {value}: {fix}")]
    Invalid {
        /// Path of the field in the scene, e.g. `material[0].poisson`.
        field: String,
        /// The offending value, as text.
        value: String,
        /// What a valid value looks like.
        fix: String,
    },
    /// A name refers to something the scene does not define.
    #[error("`{field}` refers to unknown {what} `{name}`; defined: [{known}]")]
    Unknown {
        /// Path of the field holding the reference.
        field: String,
        /// Kind of thing looked up (material, particle type, effect ...).
        what: String,
        /// The name that was not found.
        name: String,
        /// The names that do exist.
        known: String,
    },
    /// Interaction parameters are missing for a pair of materials that the scene needs.
    #[error(
        "no [[interaction]] for materials `{a}` and `{b}`: add `[[interaction]] materials = [\"{a}\", \"{b}\"]` with restitution, static_friction and rolling_friction"
    )]
    MissingPair {
        /// First material name.
        a: String,
        /// Second material name.
        b: String,
    },
    /// The time step is above the stable limit.
    #[error(
        "time step `run.dt` = {dt:e} s exceeds the stable limit {limit:e} s ({reason}); lower `run.dt`, or set `run.allow_large_time_step = true` to run anyway"
    )]
    UnstableTimeStep {
        /// Requested time step [s].
        dt: f64,
        /// Stable limit [s].
        limit: f64,
        /// Which criterion gives the limit.
        reason: String,
    },
    /// The scene text could not be parsed.
    #[error("scene: {0}")]
    Parse(String),
}

impl ConfigError {
    /// Shorthand for [`ConfigError::Invalid`].
    pub fn invalid(field: impl Into<String>, value: impl ToString, fix: impl Into<String>) -> Self {
        ConfigError::Invalid { field: field.into(), value: value.to_string(), fix: fix.into() }
    }
}

/// A failure while a simulation runs.
#[derive(Debug, Error)]
pub enum RunError {
    /// The state became unphysical: non-finite numbers, a particle leaving the domain,
    /// or motion too fast for the time step.
    #[error("unstable at step {step} (t = {time:e} s), particle id {particle}: {what}. Likely cause: {cause}")]
    Unstable {
        /// Step at which the problem was detected.
        step: u64,
        /// Simulation time [s].
        time: f64,
        /// Stable id of the particle concerned.
        particle: u64,
        /// What was observed.
        what: String,
        /// The likely cause and the fix.
        cause: String,
    },
    /// A configuration problem.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Writing output or a checkpoint failed.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// A checkpoint could not be read or does not match the scene.
    #[error("checkpoint {path}: {message}")]
    Checkpoint {
        /// The checkpoint file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// The run stopped because its [`StopFlag`](crate::model::StopFlag) was set (a
    /// signal, for instance): the step was finished and, when the run has an output
    /// directory, a checkpoint written to resume from.
    #[error("interrupted at step {step} (t = {time:.6e} s){}", match checkpoint {
        Some(c) => format!("; checkpoint {}", c.display()),
        None => "; no output directory, so no checkpoint".to_string(),
    })]
    Interrupted {
        /// The last step done.
        step: u64,
        /// Simulation time after it [s].
        time: f64,
        /// What the flag held (the signal number, when a signal handler set it).
        reason: usize,
        /// The checkpoint written to resume from, if the run has an output directory.
        checkpoint: Option<std::path::PathBuf>,
    },
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(field: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value > 0.0 { Ok(value) } else { Err(ConfigError::invalid(field, value, "must be a finite number > 0")) }
}

/// Checks that `value` is finite and within `[lo, hi]`.
pub(crate) fn in_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(ConfigError::invalid(field, value, format!("must lie in [{lo}, {hi}]")))
    }
}
