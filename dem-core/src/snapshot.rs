//! Plain, serialisable particle snapshots: what analysis and output read.
//!
//! A [`Snapshot`] is deliberately free of simulation internals so that a pile
//! exported from another code (EDEM, LIGGGHTS, a scan) can be turned into one
//! and analysed by the same functions as our own results.

use serde::{Deserialize, Serialize};

/// The state of every particle at one instant, as plain arrays (one entry per particle).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// Simulation time of the snapshot [s].
    pub time: f64,
    /// Stable particle ids.
    pub id: Vec<u64>,
    /// Particle type index (into the scene's particle types).
    pub kind: Vec<u16>,
    /// Centre positions [m].
    pub position: Vec<[f64; 3]>,
    /// Radii [m].
    pub radius: Vec<f64>,
    /// Translational velocities [m/s] (zeros when unknown).
    pub velocity: Vec<[f64; 3]>,
    /// Angular velocities [rad/s] (zeros when unknown).
    pub angular_velocity: Vec<[f64; 3]>,
    /// Total force on each particle at the last step [N] (zeros when unknown).
    pub force: Vec<[f64; 3]>,
    /// Number of touching contacts of each particle (zeros when unknown).
    pub coordination: Vec<u32>,
}

impl Snapshot {
    /// A snapshot from positions and radii alone (ids 0.., type 0, zero velocities),
    /// the form in which external piles arrive.
    ///
    /// ```
    /// let s = dem_core::Snapshot::from_positions(vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], vec![0.5, 0.5]);
    /// assert_eq!(s.len(), 2);
    /// ```
    pub fn from_positions(position: Vec<[f64; 3]>, radius: Vec<f64>) -> Self {
        let n = position.len();
        Snapshot {
            time: 0.0,
            id: (0..n as u64).collect(),
            kind: vec![0; n],
            position,
            radius,
            velocity: vec![[0.0; 3]; n],
            angular_velocity: vec![[0.0; 3]; n],
            force: vec![[0.0; 3]; n],
            coordination: vec![0; n],
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// True when the snapshot holds no particle.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }
}
