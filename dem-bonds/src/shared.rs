//! A bond set shared between the simulation and its owner.

use crate::set::BondSet;
use dem_core::output::vtk::Frame;
use dem_core::provider::{ForceProvider, ProviderEnergy, StepContext};
use dem_core::{Particles, RunError, Vec3};
use std::sync::{Arc, Mutex, MutexGuard};

/// A [`BondSet`] behind `Arc<Mutex<_>>`: give a clone to
/// [`Simulation::add_provider`](dem_core::Simulation::add_provider) and keep one to read
/// events, loads and energies while the run goes on (a boxed provider cannot be
/// reached by its concrete type). The lock is taken once per call, uncontended.
#[derive(Clone, Debug)]
pub struct SharedBonds(Arc<Mutex<BondSet>>);

impl SharedBonds {
    /// Wraps a bond set.
    pub fn new(set: BondSet) -> Self {
        SharedBonds(Arc::new(Mutex::new(set)))
    }

    /// The bond set (a panic in another holder does not make it unreadable).
    pub fn lock(&self) -> MutexGuard<'_, BondSet> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A boxed provider sharing this set.
    pub fn provider(&self) -> Box<dyn ForceProvider> {
        Box::new(self.clone())
    }
}

impl ForceProvider for SharedBonds {
    fn name(&self) -> &str {
        "bonds"
    }
    fn observe(&self, quantity: &str) -> Option<f64> {
        self.lock().observe(quantity)
    }
    fn observables(&self) -> Vec<String> {
        self.lock().observables()
    }
    fn on_reorder(&mut self, order: &[u32], particles: &Particles) {
        self.lock().on_reorder(order, particles)
    }
    fn stable_time_step(&self, particles: &Particles) -> Option<(f64, String)> {
        self.lock().stable_time_step(particles)
    }
    fn add_forces(&mut self, ctx: &StepContext, particles: &Particles, force: &mut [Vec3], torque: &mut [Vec3]) -> Result<(), RunError> {
        self.lock().add_forces(ctx, particles, force, torque)
    }
    fn after_step(&mut self, ctx: &StepContext, particles: &Particles) -> Result<(), RunError> {
        self.lock().after_step(ctx, particles)
    }
    fn energy(&self) -> ProviderEnergy {
        self.lock().energy()
    }
    fn frames(&self, particles: &Particles) -> Vec<(String, Frame)> {
        self.lock().frames(particles)
    }
    fn checkpoint(&self) -> Result<dem_core::provider::ProviderState, String> {
        self.lock().checkpoint()
    }
    fn restore(&mut self, state: &dem_core::provider::ProviderState, particles: &Particles) -> Result<(), String> {
        self.lock().restore(state, particles)
    }
}
