//! A diagnosis as a Slurm job array (`straw diagnose --emit-slurm FILE`): the scripts,
//! written from the diagnosis's own arguments, that split its runs over the tasks of an
//! array and then diagnose once from the run cache.
//!
//! - **The array** (`FILE`, `#SBATCH --array=1-N`): task `K` runs
//!   `straw diagnose <args> --shard K/N --cache DIR`, every `N`-th run of the plan (see
//!   [`crate::diagnose`]), into the run cache `DIR`. The cache takes separate writer
//!   processes at once ([`dem_core::cache::RunCache`]: atomic entries), so on a shared
//!   file system every task writes into the same directory and no merge is needed. A
//!   task's own report goes to `OUT/shard-K`.
//! - **The final job** ([`final_script_path`]: `FILE` with `.final` before its
//!   extension): the same `straw diagnose` without `--shard`; it reads every run from the
//!   cache (and runs any a failed task left out) and writes the diagnosis to `OUT`.
//!   Submit it with `--dependency=afterok:<array job>` ([`submit_command`]), so it
//!   starts once every task has succeeded.
//!
//! Every path in the scripts is absolute (the `straw` binary, the scene, the
//! measurements, the cache and the output), so the jobs do not depend on the directory
//! they start in, and every argument is quoted for the shell ([`quote`]). The `#SBATCH`
//! lines hold no path: Slurm writes the logs (`straw-diagnose-<job>_<task>.out`) where
//! `sbatch` was called. Options such as `--partition` or `--time` are given on the
//! `sbatch` command line, which overrides the scripts' `#SBATCH` lines.
//!
//! ```
//! use std::path::{Path, PathBuf};
//! use straw_model::slurm::{SlurmDiagnosis, final_script_path};
//! let job = SlurmDiagnosis {
//!     straw: PathBuf::from("/opt/straw/bin/straw"),
//!     args: vec!["--measurements".into(), "/data/my lab.toml".into(), "--seeds".into(), "1:3".into()],
//!     cache: PathBuf::from("/scratch/cache"),
//!     out: PathBuf::from("/scratch/diagnose"),
//!     tasks: 4,
//!     cpus_per_task: 1,
//! };
//! let file = Path::new("/scratch/diagnose.sbatch");
//! let s = job.scripts(file)?;
//! assert!(s.array.contains("#SBATCH --array=1-4\n"));
//! assert!(s.array.contains("'/data/my lab.toml'"));
//! assert!(s.array.contains("--shard \"${SLURM_ARRAY_TASK_ID}/4\""));
//! assert!(!s.final_job.contains("--shard"));
//! assert_eq!(final_script_path(file), Path::new("/scratch/diagnose.final.sbatch"));
//! # Ok::<(), anyhow::Error>(())
//! ```

use std::path::{Path, PathBuf};

/// The job name of the array; the final job's is this with `-final`.
pub const JOB_NAME: &str = "straw-diagnose";

/// What a Slurm diagnosis runs.
#[derive(Clone, Debug, PartialEq)]
pub struct SlurmDiagnosis {
    /// The `straw` binary (absolute).
    pub straw: PathBuf,
    /// The arguments of `straw diagnose` other than `--cache`, `--out`, `--jobs` and
    /// `--shard`, paths already absolute (`--scene`, `--measurements`, `--seeds`,
    /// `--candidates`, `--baseline`, `--probe`, `--set`).
    pub args: Vec<String>,
    /// The run cache every task writes into and the final job reads (absolute).
    pub cache: PathBuf,
    /// The final diagnosis's output directory (absolute); task `K` writes its shard
    /// report to `out/shard-K`.
    pub out: PathBuf,
    /// Tasks of the array (`N` of `--shard K/N`), at least 1.
    pub tasks: usize,
    /// Cores of each task (`--cpus-per-task`, and the `--jobs` of its `straw diagnose`).
    pub cpus_per_task: usize,
}

/// The two scripts.
#[derive(Clone, Debug, PartialEq)]
pub struct SlurmScripts {
    /// The job array.
    pub array: String,
    /// The final one-process diagnosis.
    pub final_job: String,
    /// Where the final script goes ([`final_script_path`] of the array's file).
    pub final_path: PathBuf,
}

/// `s` quoted for a POSIX shell: in single quotes, each `'` written as `'\''`; a plain
/// word (letters, digits and `-_./:=,+@%`) as it is.
///
/// ```
/// use straw_model::slurm::quote;
/// assert_eq!(quote("/a/b.toml"), "/a/b.toml");
/// assert_eq!(quote("my lab's file"), "'my lab'\\''s file'");
/// assert_eq!(quote(""), "''");
/// ```
pub fn quote(s: &str) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "-_./:=,+@%".contains(c);
    if !s.is_empty() && s.chars().all(plain) { s.to_string() } else { format!("'{}'", s.replace('\'', "'\\''")) }
}

/// The final job's script next to the array's: `diagnose.sbatch` ->
/// `diagnose.final.sbatch`, `run` -> `run.final`.
pub fn final_script_path(array: &Path) -> PathBuf {
    let stem = array.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match array.extension() {
        Some(ext) => format!("{stem}.final.{}", ext.to_string_lossy()),
        None => format!("{stem}.final"),
    };
    array.with_file_name(name)
}

/// The shell command that submits the array and then the final job after every task
/// succeeded (`sbatch --parsable` prints `jobid` or `jobid;cluster`).
pub fn submit_command(array: &Path, final_job: &Path) -> String {
    format!(
        "jid=$(sbatch --parsable {}) && sbatch --dependency=afterok:${{jid%%;*}} {}",
        quote(&array.to_string_lossy()),
        quote(&final_job.to_string_lossy())
    )
}

fn text(what: &str, p: &Path) -> anyhow::Result<String> {
    anyhow::ensure!(p.is_absolute(), "{what} `{}`: give an absolute path (the jobs start in another directory)", p.display());
    let s = p.to_str().ok_or_else(|| anyhow::anyhow!("{what} `{}`: the path is not UTF-8; rename it", p.display()))?;
    anyhow::ensure!(!s.contains('\n') && !s.contains('\0'), "{what} `{}`: the path holds a line break; rename it", p.display());
    Ok(s.to_string())
}

impl SlurmDiagnosis {
    /// The scripts; `array_file` is where the array's script will be written (absolute),
    /// the final one goes to [`final_script_path`] of it. Errors on a relative or
    /// non-UTF-8 path, no task or no core.
    pub fn scripts(&self, array_file: &Path) -> anyhow::Result<SlurmScripts> {
        anyhow::ensure!(self.tasks >= 1, "--slurm-tasks {}: give at least 1 task", self.tasks);
        anyhow::ensure!(self.cpus_per_task >= 1, "--jobs {}: give each task at least 1 core", self.cpus_per_task);
        let straw = text("the straw binary", &self.straw)?;
        let cache = text("--cache", &self.cache)?;
        let out = text("--out", &self.out)?;
        let array_text = text("--emit-slurm", array_file)?;
        let final_path = final_script_path(array_file);
        let final_text = text("--emit-slurm", &final_path)?;
        for a in &self.args {
            anyhow::ensure!(!a.contains('\0'), "argument `{a}` holds a NUL byte");
            anyhow::ensure!(
                !["--cache", "--out", "--shard", "--jobs"].contains(&a.as_str()),
                "argument {a}: the scripts set it themselves"
            );
        }
        // One line per option: a flag and the values after it.
        let mut args = String::new();
        for (i, a) in self.args.iter().enumerate() {
            let sep = if i == 0 || a.starts_with("--") { " \\\n    " } else { " " };
            args.push_str(sep);
            args.push_str(&quote(a));
        }
        let (n, j) = (self.tasks, self.cpus_per_task);
        let submit = submit_command(Path::new(&array_text), Path::new(&final_text));
        let header = |what: &str| {
            format!(
                "#!/bin/bash\n\
                 # {what}\n\
                 # Written by `straw diagnose --emit-slurm` (straw_model::slurm). Submit the array, then the\n\
                 # final diagnosis once every task has succeeded:\n\
                 #   {submit}\n\
                 # sbatch options (--partition, --time, ...) on the command line override the lines below.\n"
            )
        };
        let array = format!(
            "{}#SBATCH --job-name={JOB_NAME}\n\
             #SBATCH --array=1-{n}\n\
             #SBATCH --ntasks=1\n\
             #SBATCH --cpus-per-task={j}\n\
             #SBATCH --output={JOB_NAME}-%A_%a.out\n\
             set -euo pipefail\n\
             : \"${{SLURM_ARRAY_TASK_ID:?submit this script with sbatch, as a job array}}\"\n\
             exec {} diagnose{args} \\\n    --jobs {j} \\\n    --cache {} \\\n    --out {}/shard-\"${{SLURM_ARRAY_TASK_ID}}\" \\\n    --shard \"${{SLURM_ARRAY_TASK_ID}}/{n}\"\n",
            header(&format!(
                "Task K of {n} runs runs K, K+{n}, K+2x{n}, ... of the diagnosis's plan (--shard K/{n}) into the run cache; the final job is {}.",
                quote(&final_text)
            )),
            quote(&straw),
            quote(&cache),
            quote(&out),
        );
        let final_job = format!(
            "{}#SBATCH --job-name={JOB_NAME}-final\n\
             #SBATCH --ntasks=1\n\
             #SBATCH --cpus-per-task={j}\n\
             #SBATCH --output={JOB_NAME}-final-%j.out\n\
             set -euo pipefail\n\
             exec {} diagnose{args} \\\n    --jobs {j} \\\n    --cache {} \\\n    --out {}\n",
            header(&format!("The one-process diagnosis after the array {}: it reads every run from the cache.", quote(&array_text))),
            quote(&straw),
            quote(&cache),
            quote(&out),
        );
        Ok(SlurmScripts { array, final_job, final_path })
    }

    /// Writes both scripts (executable) and returns their paths.
    pub fn write(&self, array_file: &Path) -> anyhow::Result<(PathBuf, PathBuf)> {
        let s = self.scripts(array_file)?;
        if let Some(dir) = array_file.parent() {
            std::fs::create_dir_all(dir)?;
        }
        for (path, body) in [(array_file, &s.array), (s.final_path.as_path(), &s.final_job)] {
            dem_core::output::write_atomic(path, body.as_bytes())?;
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))?;
            }
        }
        Ok((array_file.to_path_buf(), s.final_path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job() -> SlurmDiagnosis {
        SlurmDiagnosis {
            straw: PathBuf::from("/opt/my straw/straw"),
            args: ["--scene", "/s/pile-diag.toml", "--measurements", "/m/it's.toml", "--seeds", "1,2", "--candidates", "jkr,rolling"]
                .map(String::from)
                .to_vec(),
            cache: PathBuf::from("/c/cache"),
            out: PathBuf::from("/o/out dir"),
            tasks: 3,
            cpus_per_task: 2,
        }
    }

    #[test]
    fn the_array_runs_one_shard_per_task_into_the_cache() {
        let s = job().scripts(Path::new("/w/diag.sbatch")).unwrap();
        let lines: Vec<&str> = s.array.lines().collect();
        assert_eq!(lines[0], "#!/bin/bash");
        for want in [
            "#SBATCH --job-name=straw-diagnose",
            "#SBATCH --array=1-3",
            "#SBATCH --ntasks=1",
            "#SBATCH --cpus-per-task=2",
            "#SBATCH --output=straw-diagnose-%A_%a.out",
            "set -euo pipefail",
            "exec '/opt/my straw/straw' diagnose \\",
            "    --scene /s/pile-diag.toml \\",
            "    --measurements '/m/it'\\''s.toml' \\",
            "    --seeds 1,2 \\",
            "    --candidates jkr,rolling \\",
            "    --jobs 2 \\",
            "    --cache /c/cache \\",
            "    --out '/o/out dir'/shard-\"${SLURM_ARRAY_TASK_ID}\" \\",
            "    --shard \"${SLURM_ARRAY_TASK_ID}/3\"",
        ] {
            assert!(lines.contains(&want), "no line `{want}` in\n{}", s.array);
        }
        // The #SBATCH lines come before the first command (sbatch stops reading there).
        let first_cmd = lines.iter().position(|l| !l.starts_with('#')).unwrap();
        assert!(lines.iter().skip(first_cmd).all(|l| !l.starts_with("#SBATCH")));
        assert!(
            s.array.contains("#   jid=$(sbatch --parsable /w/diag.sbatch) && sbatch --dependency=afterok:${jid%%;*} /w/diag.final.sbatch")
        );
    }

    #[test]
    fn the_final_job_diagnoses_once_from_the_same_cache() {
        let s = job().scripts(Path::new("/w/diag.sbatch")).unwrap();
        assert_eq!(s.final_path, Path::new("/w/diag.final.sbatch"));
        let lines: Vec<&str> = s.final_job.lines().collect();
        for want in ["#SBATCH --job-name=straw-diagnose-final", "    --cache /c/cache \\", "    --out '/o/out dir'", "    --jobs 2 \\"] {
            assert!(lines.contains(&want), "no line `{want}` in\n{}", s.final_job);
        }
        assert!(!s.final_job.contains("--shard") && !s.final_job.contains("--array"));
        // The same diagnosis arguments in the same order as the array's.
        let args = |t: &str| {
            t.lines().skip_while(|l| !l.starts_with("exec")).take_while(|l| !l.contains("--jobs")).map(String::from).collect::<Vec<_>>()
        };
        assert_eq!(args(&s.array), args(&s.final_job));
    }

    #[test]
    fn quoting_survives_the_shell() {
        // What bash reads back from a quoted word is the word.
        for w in ["plain", "with space", "it's", "$HOME `x` \"q\" \\ ;|&", "", "tab\there"] {
            let out = std::process::Command::new("sh").arg("-c").arg(format!("printf %s {}", quote(w))).output();
            let Ok(out) = out else { return }; // no shell here: the unit tests above still hold
            assert_eq!(String::from_utf8_lossy(&out.stdout), w, "quote({w:?}) = {}", quote(w));
        }
    }

    #[test]
    fn bad_input_is_named() {
        let mut j = job();
        j.cache = PathBuf::from("out/cache");
        let e = j.scripts(Path::new("/w/d.sbatch")).unwrap_err().to_string();
        assert!(e.contains("--cache `out/cache`: give an absolute path"), "{e}");
        let mut j = job();
        j.tasks = 0;
        assert!(j.scripts(Path::new("/w/d.sbatch")).unwrap_err().to_string().contains("at least 1 task"));
        let mut j = job();
        j.args.push("--shard".into());
        assert!(j.scripts(Path::new("/w/d.sbatch")).unwrap_err().to_string().contains("the scripts set it themselves"));
        assert!(job().scripts(Path::new("d.sbatch")).is_err());
        assert_eq!(final_script_path(Path::new("/w/run")), Path::new("/w/run.final"));
    }
}
