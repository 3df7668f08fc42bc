//! The report of `straw run`: what the run produced first (the bed: particles, height,
//! solid fraction, settled or not by kinetic energy; side and top views coloured by
//! speed), then how it ran (stages, time step, throughput, energy budget).

use dem_analysis::bed::{self, Bed};
use dem_analysis::report::sig;
use dem_analysis::views::{self, Colouring};
use dem_core::Simulation;
use dem_core::model::{Experiment, ExperimentSummary};
use std::path::{Path, PathBuf};

/// Per-particle masses (0 for frozen particles) and kinetic energies of `sim`.
fn masses_and_energies(sim: &Simulation) -> (Vec<f64>, Vec<f64>) {
    let p = sim.particles();
    let mass: Vec<f64> = (0..p.len()).map(|i| if p.inv_mass[i] > 0.0 { p.mass[i] } else { 0.0 }).collect();
    let kinetic = (0..p.len())
        .map(|i| {
            let inertia = if p.inv_inertia[i] > 0.0 { 1.0 / p.inv_inertia[i] } else { 0.0 };
            0.5 * mass[i] * p.vel[i].norm_squared() + 0.5 * inertia * p.omega[i].norm_squared()
        })
        .collect();
    (mass, kinetic)
}

/// "2,400" for 2400.
fn count(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (k, c) in digits.chars().enumerate() {
        if k > 0 && (digits.len() - k).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// Particles per type, free and frozen: "2,000 straw; 400 floor (frozen)".
fn particles_line(sim: &Simulation) -> String {
    let p = sim.particles();
    let names: Vec<&str> = sim.scene().particle_types.iter().map(|t| t.name.as_str()).collect();
    let mut free = vec![0usize; names.len().max(1)];
    let mut frozen = vec![0usize; names.len().max(1)];
    for i in 0..p.len() {
        let k = (p.kind[i] as usize).min(free.len() - 1);
        if p.inv_mass[i] > 0.0 { free[k] += 1 } else { frozen[k] += 1 }
    }
    let mut parts = Vec::new();
    for (k, name) in names.iter().enumerate() {
        if free[k] > 0 {
            parts.push(format!("{} {name}", count(free[k])));
        }
        if frozen[k] > 0 {
            parts.push(format!("{} {name} (frozen)", count(frozen[k])));
        }
    }
    parts.join("; ")
}

/// The headline: what the run produced.
fn headline(sim: &Simulation, b: &Bed) -> String {
    let n = sim.particles().len();
    let frozen = if b.frozen > 0 { format!(" on {} frozen", count(b.frozen)) } else { String::new() };
    let phi = b.solid_fraction.map(|f| format!(", solid fraction {}", sig(f, 2))).unwrap_or_default();
    let rest = match b.settled {
        Some(true) => format!(
            "settled (kinetic energy {} of the energy to lift each particle by its diameter; settled below {})",
            sig(b.rest_ratio(), 2),
            sig(bed::SETTLED_RATIO, 1)
        ),
        Some(false) => format!(
            "NOT settled (kinetic energy {} of the energy to lift each particle by its diameter; settled below {})",
            sig(b.rest_ratio(), 2),
            sig(bed::SETTLED_RATIO, 1)
        ),
        None => "no gravity, so no state of rest to judge".to_string(),
    };
    format!("**{} particles: {} free{frozen} form a bed {} mm high{phi}; {rest}.**", count(n), count(b.particles), sig(b.height * 1e3, 3))
}

/// Writes `report.md` and the views (`view-side.svg`, `view-top.svg`) into `out`;
/// returns the report's text and the files written.
pub fn write(exp: &Experiment, summary: &ExperimentSummary, out: &Path) -> anyhow::Result<(String, Vec<PathBuf>)> {
    let sim = exp.simulation();
    let snapshot = sim.particles().snapshot(sim.time());
    let (mass, kinetic) = masses_and_energies(sim);
    let g = sim.gravity();
    let mut text = String::from("# Run report\n\n");
    let mut files = Vec::new();
    match bed::measure(&snapshot, &mass, &kinetic, [g.x, g.y, g.z]) {
        Ok(b) => {
            text.push_str(&headline(sim, &b));
            text.push_str("\n\n");
            match views::write_views(&snapshot, &Colouring::speed(&snapshot), "end of the run", out) {
                Ok(v) => {
                    text.push_str("![side view, coloured by speed](view-side.svg) ![top view, coloured by speed](view-top.svg)\n\n");
                    files.extend(v);
                }
                Err(e) => text.push_str(&format!("(no views: {e})\n\n")),
            }
            text.push_str("| result | value |\n|---|---|\n");
            text.push_str(&format!("| particles | {} |\n", particles_line(sim)));
            text.push_str(&format!(
                "| bed height | {} mm (bottom {} mm, top {} mm: the 95th percentile of the free particles' tops) |\n",
                sig(b.height * 1e3, 3),
                sig(b.bottom * 1e3, 3),
                sig(b.top * 1e3, 3)
            ));
            text.push_str(&format!(
                "| solid fraction | {} |\n",
                b.solid_fraction
                    .map(|f| format!(
                        "{} (particle volume between 20 % and 80 % of the height over that slab of the bed's footprint)",
                        sig(f, 3)
                    ))
                    .unwrap_or_else(|| "- (the bed is less than three particle diameters high)".into())
            ));
            text.push_str(&format!(
                "| kinetic energy | {} J ({} of {} J, the energy to lift each free particle by its diameter) |\n",
                sig(b.kinetic_energy, 2),
                sig(b.rest_ratio(), 2),
                sig(b.lift_energy, 2)
            ));
            text.push_str(&format!("| mean particle radius | {} mm |\n", sig(b.mean_radius * 1e3, 3)));
            if let Some(last) = summary.stages.last() {
                text.push_str(&format!(
                    "| last stage | `{}`, ended by {} at t = {} s |\n",
                    last.name,
                    last.ended_by,
                    sig(last.end_time, 4)
                ));
            }
        }
        Err(e) => text.push_str(&format!("**{} particles; no bed to measure: {e}.**\n", count(sim.particles().len()))),
    }
    text.push_str("\n## Run\n\n| stage | from [s] | to [s] | steps | ended by | removed |\n|---|---|---|---|---|---|\n");
    for s in &summary.stages {
        let removed = s.removed.iter().map(|(r, n)| format!("{n} ({r})")).collect::<Vec<_>>().join(", ");
        text.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            s.name,
            sig(s.start_time, 4),
            sig(s.end_time, 4),
            s.steps,
            s.ended_by,
            removed
        ));
    }
    let e = summary.energy;
    let drift = (e.total() - summary.energy_start.total()) / summary.energy_start.total().abs().max(f64::MIN_POSITIVE);
    text.push_str(&format!(
        "\n| quantity | value |\n|---|---|\n| steps (whole run) | {} |\n| steps (this call{}) | {} |\n| simulated time | {} s |\n| time step | {} s ({}) |\n| wall time (this call) | {} s |\n| throughput | {} particle-steps/s |\n| neighbour-list builds | {} |\n| contacts per particle | {} |\n| threads | {} |\n| model hash | `{}` |\n",
        summary.run_steps,
        if summary.run_steps > summary.steps { ", a resume" } else { "" },
        summary.steps,
        sig(sim.time(), 4),
        sig(sim.dt(), 3),
        sim.time_step_limit().reason(),
        sig(summary.seconds, 2),
        sig(summary.particle_steps_per_second, 2),
        sim.neighbour_search().builds,
        sig(2.0 * sim.contact_count() as f64 / sim.particles().len().max(1) as f64, 2),
        sim.threads(),
        summary.model_hash
    ));
    let meaning = if e.dissipation_untracked {
        "; the contacts' dissipation was not booked (`run.track_dissipation = false`), so this is no measure of the time-integration error"
    } else {
        ": the time-integration error, second order in the time step (halving `run.dt` cuts it about four times; `tests/tests/energy_budget.rs`)"
    };
    text.push_str(&format!(
        "\n## Energy budget [J]\n\nAt the end of the run:\n\n```\n{e}\n```\n\nThe total (kinetic + potential + stored + dissipated + removed - work in) changed by {} of itself over the whole run (from its first step, resumes included){meaning}.\n",
        sig(drift, 2)
    ));
    if let Some(p) = &summary.pvd {
        let script = p.with_file_name("open_in_paraview.py");
        text.push_str(&format!(
            "\nFrames: `{}` (ParaView){}.\n",
            p.display(),
            if script.exists() {
                format!("; `pvpython {}` opens them as spheres coloured by speed", script.display())
            } else {
                String::new()
            }
        ));
    }
    let report = out.join("report.md");
    dem_core::output::write_atomic(&report, text.as_bytes())?;
    files.push(report);
    Ok((text, files))
}

#[cfg(test)]
mod tests {
    use super::count;

    #[test]
    fn counts_get_thousands_separators() {
        assert_eq!(count(0), "0");
        assert_eq!(count(999), "999");
        assert_eq!(count(2400), "2,400");
        assert_eq!(count(1234567), "1,234,567");
    }
}
