//! Runs of the scene's schedule, with frames.

use super::*;

impl Simulation {
    /// A VTK frame of the particles.
    pub fn particle_frame(&self) -> Frame {
        snapshot_frame(&self.particles.snapshot(self.time))
    }

    /// A VTK frame of the contacts as line cells between particle centres, with
    /// normal and tangential force.
    pub fn contact_frame(&self) -> Frame {
        let contacts = self.contacts();
        let points = self.particles.pos.iter().map(crate::math::arr3).collect();
        let lines = contacts.iter().map(|c| [c.index_i as u32, c.index_j as u32]).collect();
        let cell_fields = vec![
            Field {
                name: "normal_force".into(),
                data: FieldData::Vectors(contacts.iter().map(|c| crate::math::arr3(&c.normal_force)).collect()),
            },
            Field {
                name: "tangential_force".into(),
                data: FieldData::Vectors(contacts.iter().map(|c| crate::math::arr3(&c.tangential_force)).collect()),
            },
            Field {
                name: "normal_force_magnitude".into(),
                data: FieldData::Scalars(contacts.iter().map(|c| c.normal_force.norm()).collect()),
            },
        ];
        Frame { points, cells: Cells::Lines(lines), point_fields: Vec::new(), cell_fields }
    }

    /// Writes one output frame (particles, contacts if asked, provider parts) into
    /// the series in `dir`, creating it on first use.
    pub fn write_frame(&mut self, dir: &Path) -> Result<Vec<PathBuf>, RunError> {
        if self.series.as_ref().is_none_or(|s| s.pvd_path().parent() != Some(dir)) {
            self.series = Some(FrameSeries::create(dir, &self.scene.output.prefix)?);
        }
        let mut parts: Vec<(String, Frame)> = vec![("particles".into(), self.particle_frame())];
        if self.scene.output.contacts {
            parts.push(("contacts".into(), self.contact_frame()));
        }
        for prov in &self.providers {
            parts.extend(prov.frames(&self.particles));
        }
        let refs: Vec<(&str, &Frame)> = parts.iter().map(|(n, f)| (n.as_str(), f)).collect();
        let time = self.time;
        Ok(self.series.as_mut().expect("series was just created").write_frame(time, &refs)?)
    }

    /// The `.pvd` index of the frames written so far, if any.
    pub fn pvd_path(&self) -> Option<&Path> {
        self.series.as_ref().map(|s| s.pvd_path())
    }

    /// Number of steps the scene's `[run]` asks for.
    pub fn scheduled_steps(&self) -> u64 {
        match (self.scene.run.steps, self.scene.run.duration) {
            (Some(s), _) => s,
            (None, Some(d)) => (d / self.dt).ceil() as u64,
            (None, None) => 0,
        }
    }

    /// Runs the scene's schedule from the current step: frames every `output.every`
    /// steps, checkpoints every `output.checkpoint_every` steps. `progress` is called
    /// after every step. On an instability the frames and checkpoint written so far
    /// are kept, and a last frame of the failing state is written for inspection.
    pub fn run(&mut self, mut progress: impl FnMut(&Simulation) + Send) -> Result<RunSummary, RunError> {
        let total = self.scheduled_steps();
        let out = self.scene.output.clone();
        let dir = out.dir.as_ref().map(PathBuf::from);
        let pool = self.pool.clone();
        let started = std::time::Instant::now();
        let first_step = self.step;
        let energy_start = self.energy();
        pool.install(|| {
            if let Some(d) = &dir
                && (self.step == 0 || self.series.is_none())
            {
                self.write_frame(d)?;
            }
            while self.step < total {
                if let Err(e) = self.step_inner() {
                    if let Some(d) = &dir {
                        let _ = self.write_frame(d);
                    }
                    return Err(e);
                }
                progress(self);
                if let Some(d) = &dir {
                    if (out.every > 0 && self.step.is_multiple_of(out.every)) || self.step == total {
                        self.write_frame(d)?;
                    }
                    if out.checkpoint_every > 0 && self.step.is_multiple_of(out.checkpoint_every) {
                        self.save_checkpoint(&d.join("checkpoint.json"))?;
                    }
                }
            }
            Ok(())
        })?;
        let seconds = started.elapsed().as_secs_f64();
        let steps = self.step - first_step;
        Ok(RunSummary {
            steps,
            time: self.time,
            seconds,
            particle_steps_per_second: (steps as f64 * self.particles.len() as f64) / seconds.max(1e-12),
            pvd: self.pvd_path().map(Path::to_path_buf),
            energy_start,
            energy: self.energy(),
            neighbour_builds: self.search.builds,
            timings: self.timings,
        })
    }
}
