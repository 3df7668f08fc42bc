//! A clean Ctrl-C: SIGINT and SIGTERM set dem-core's process stop flag
//! ([`dem_core::model::StopFlag::process`]); every running experiment then finishes its
//! step, writes `checkpoint.ckpt` and its records, and returns
//! [`RunError::Interrupted`]; `main` prints how to resume and exits with 128 + the
//! signal's number (130 for SIGINT, 143 for SIGTERM). A second signal ends the process
//! at once.

use anyhow::{Context, Result};
use dem_core::RunError;
use dem_core::model::StopFlag;
use signal_hook::consts::{SIGINT, SIGTERM};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Wires SIGINT and SIGTERM to the process stop flag (the first of either asks the
/// runs to stop; a second one exits with 128 + its number straight away).
pub fn install() -> Result<()> {
    let flag = StopFlag::process();
    let asked = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        // Registered first, so it sees the flag as it was before this signal.
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&asked))
            .with_context(|| format!("cannot install the handler of signal {sig}"))?;
        signal_hook::flag::register(sig, Arc::clone(&asked)).with_context(|| format!("cannot install the handler of signal {sig}"))?;
        signal_hook::flag::register_usize(sig, flag.handle(), sig as usize)
            .with_context(|| format!("cannot install the handler of signal {sig}"))?;
    }
    Ok(())
}

/// Runs `cli`; an interruption is told with the command that resumes it and gives the
/// exit status 128 + signal, any other error is printed as anyhow prints it.
pub fn main(cli: impl FnOnce() -> Result<()>) -> ExitCode {
    let Err(e) = cli() else {
        return ExitCode::SUCCESS;
    };
    let interrupted = e.chain().find_map(|c| match c.downcast_ref::<RunError>() {
        Some(RunError::Interrupted { step, time, reason, checkpoint }) => Some((*step, *time, *reason, checkpoint.clone())),
        _ => None,
    });
    match interrupted {
        Some((step, time, reason, checkpoint)) => {
            let name = match reason as i32 {
                SIGINT => "SIGINT".to_string(),
                SIGTERM => "SIGTERM".to_string(),
                r => format!("stop request {r}"),
            };
            match checkpoint {
                Some(c) => eprintln!(
                    "\ninterrupted ({name}) at step {step} (t = {} s); checkpoint {}; resume with: {}",
                    dem_analysis::diagnose::num(time),
                    c.display(),
                    resume_command()
                ),
                None => eprintln!("\ninterrupted ({name}) at step {step}; the run has no output directory, so nothing to resume from"),
            }
            ExitCode::from(u8::try_from(128 + reason).unwrap_or(1))
        }
        None => {
            // The message and its causes, without a backtrace: this is an error of the
            // input or the run, not of the program (a panic still prints one).
            eprintln!("Error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("\nCaused by:\n    {cause}");
            }
            ExitCode::FAILURE
        }
    }
}

/// This process's command line with `--resume` added (once), quoted for a POSIX shell.
fn resume_command() -> String {
    let mut args: Vec<String> = std::env::args().collect();
    if !args.iter().skip(1).any(|a| a == "--resume") {
        args.push("--resume".into());
    }
    args.iter().map(|a| shell_quote(a)).collect::<Vec<_>>().join(" ")
}

fn shell_quote(a: &str) -> String {
    if !a.is_empty() && a.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=,:+@%".contains(c)) {
        a.to_string()
    } else {
        format!("'{}'", a.replace('\'', r"'\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::shell_quote;

    #[test]
    fn arguments_with_spaces_or_quotes_are_quoted_for_the_shell() {
        assert_eq!(shell_quote("--set"), "--set");
        assert_eq!(shell_quote("contact.default.friction=0.3"), "contact.default.friction=0.3");
        assert_eq!(shell_quote("out dir"), "'out dir'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote(""), "''");
    }
}
