//! A PLY point cloud as the object of grasp requests: [`PointCloud::object`] checks that the cloud
//! has what a request needs (a category, a part mask) and borrows its parts; [`Object::request`]
//! builds the [`Request`] for a task. Every caller that asks for grasps on a PLY (the CLI's
//! `once`, `bench` and `eval`, the examples) goes through these two steps.

use crate::engine::{RefineOptions, Request, SamplerOptions};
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

/// A request's settings other than the object and the task (defaults for λ and the minimum
/// part size: [`crate::engine::request::DEFAULT_LAMBDA`],
/// [`crate::engine::request::DEFAULT_MIN_PART_POINTS`]).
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
    /// Refinement and selection score.
    pub refine: RefineOptions,
    /// Sampler and steps.
    pub sampler: SamplerOptions,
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
            refine: p.refine,
            sampler: p.sampler,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(category: Option<&str>, mask: Option<Vec<u16>>) -> PointCloud {
        PointCloud {
            points: vec![[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]],
            part_mask: mask,
            category: category.map(str::to_string),
            part_labels: vec!["body".into(), "handle".into()],
        }
    }

    #[test]
    fn request_carries_the_cloud_and_the_settings() {
        let pc = cloud(Some("mug"), Some(vec![1, 2]));
        let obj = pc.object(None).unwrap();
        let p = RequestParams {
            seed: 7,
            samples_per_part: 3,
            lambda: 0.01,
            min_part_points: 5,
            refine: RefineOptions::OFF,
            sampler: SamplerOptions::PAPER,
        };
        let r = obj.request("use", p);
        assert_eq!((r.seed, r.samples_per_part, r.lambda, r.min_part_points), (7, 3, 0.01, 5));
        assert_eq!((r.category, r.task), ("mug", "use"));
        assert_eq!(r.part_labels, ["body", "handle"]);
        assert_eq!((r.points, r.part_mask), (&pc.points[..], &[1u16, 2][..]));
        assert_eq!(pc.object(Some("cup")).unwrap().category, "cup");
    }

    #[test]
    fn category_is_checked_before_the_mask() {
        assert_eq!(cloud(None, None).object(None), Err(ObjectError::NoCategory));
        assert_eq!(cloud(Some("mug"), None).object(None), Err(ObjectError::NoPartMask));
        assert_eq!(cloud(None, None).object(Some("mug")), Err(ObjectError::NoPartMask));
    }
}
