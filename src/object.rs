//! A PLY point cloud as the object of grasp requests: [`PointCloud::object`] checks that the cloud
//! has what a request needs (a category, a part mask) and borrows its parts; [`Object::request`]
//! builds the [`Request`] for a task. Every caller that asks for grasps on a PLY (the CLI's
//! `once`, `bench` and `eval`, the examples) goes through these two steps.

use crate::engine::request::{DEFAULT_LAMBDA, DEFAULT_MIN_PART_POINTS};
use crate::engine::Request;
use crate::ply::PointCloud;

/// Why a point cloud cannot be the object of a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ObjectError {
    /// No category was given and the PLY has no `comment category` line.
    #[error("the PLY has no `comment category`")]
    NoCategory,
    /// The PLY's vertices have no `part_mask` property.
    #[error("the PLY has no part_mask property")]
    NoPartMask,
}

/// A request's settings other than the object and the task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RequestParams {
    /// Seed of every random choice.
    pub seed: u64,
    /// Samples per part (K).
    pub samples_per_part: usize,
    /// λ of the consistency measure (m).
    pub lambda: f32,
    /// Parts with fewer points are skipped.
    pub min_part_points: usize,
}

impl Default for RequestParams {
    /// Seed 0, one sample per part, the default λ and minimum part size.
    fn default() -> Self {
        Self {
            seed: 0,
            samples_per_part: 1,
            lambda: DEFAULT_LAMBDA,
            min_part_points: DEFAULT_MIN_PART_POINTS,
        }
    }
}

/// A point cloud ready for requests: its category, part labels (borrowed as `&str`, the way
/// [`Request::part_labels`] takes them), points and part mask.
#[derive(Debug, Clone, PartialEq)]
pub struct Object<'a> {
    /// Object category.
    pub category: &'a str,
    /// Part labels in part-index order.
    pub part_labels: Vec<&'a str>,
    /// Points (m).
    pub points: &'a [[f32; 3]],
    /// Part mask per point.
    pub part_mask: &'a [u16],
}

impl PointCloud {
    /// This cloud as the object of requests; `category` (if given) replaces the PLY's
    /// `comment category`. Checks the category first, then the part mask.
    pub fn object<'a>(&'a self, category: Option<&'a str>) -> Result<Object<'a>, ObjectError> {
        let category = category.or(self.category.as_deref()).ok_or(ObjectError::NoCategory)?;
        let part_mask = self.part_mask.as_deref().ok_or(ObjectError::NoPartMask)?;
        Ok(Object {
            category,
            part_labels: self.part_labels.iter().map(String::as_str).collect(),
            points: &self.points,
            part_mask,
        })
    }
}

impl Object<'_> {
    /// The request for `task` on this object with settings `p`.
    pub fn request<'r>(&'r self, task: &'r str, p: RequestParams) -> Request<'r> {
        Request {
            seed: p.seed,
            samples_per_part: p.samples_per_part,
            lambda: p.lambda,
            min_part_points: p.min_part_points,
            category: self.category,
            task,
            part_labels: &self.part_labels,
            points: self.points,
            part_mask: self.part_mask,
        }
    }
}
