//! Vector type used throughout the workspace.

/// A 3-vector of `f64` (nalgebra), the one math type of the workspace.
pub type Vec3 = nalgebra::Vector3<f64>;

/// Converts a plain array into a [`Vec3`].
#[inline]
pub fn vec3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// Converts a [`Vec3`] into a plain array (for serde and output).
#[inline]
pub fn arr3(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}
