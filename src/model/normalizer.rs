//! `normalizer`: the affine map between the network's normalised grasp space and the 61-d grasp
//! (docs/MODEL.md, "Grasp vector"): `grasp = x · scale + offset`, per dimension.

use super::loader::{Loader, ModelError};

/// Per-dimension `offset` and `scale` (`d_x` each; radians, β units and metres per unit).
#[derive(Debug, Clone)]
pub struct Normalizer {
    /// `normalizer.offset`.
    pub offset: Vec<f32>,
    /// `normalizer.scale`.
    pub scale: Vec<f32>,
}

impl Normalizer {
    pub(super) fn load(l: &Loader<'_>) -> Result<Self, ModelError> {
        Ok(Self { offset: l.f32("offset")?.to_vec(), scale: l.f32("scale")?.to_vec() })
    }

    /// `grasp[i] = x[i] · scale[i] + offset[i]` (f32, this order).
    pub fn denormalise(&self, x: &[f32], grasp: &mut [f32]) {
        for (i, g) in grasp.iter_mut().enumerate() {
            *g = x[i] * self.scale[i] + self.offset[i];
        }
    }

    /// The inverse, `(grasp[i] − offset[i]) / scale[i]` (for tests and tools).
    pub fn normalise(&self, grasp: &[f32], x: &mut [f32]) {
        for (i, v) in x.iter_mut().enumerate() {
            *v = (grasp[i] - self.offset[i]) / self.scale[i];
        }
    }
}
