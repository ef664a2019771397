//! # partdex
//!
//! On-robot inference runtime for PartDexTOG: task-oriented dexterous grasps from an object
//! point cloud, its part segmentation, the category and the task. See `README.md` for the quick
//! start and `../shared/SPEC.md` (in the project's shared folder) for the specification.
//!
//! Modules, one per concept:
//! - [`config`]: network sizes and the tensor list they imply;
//! - [`bank`]: the description-embedding bank;
//! - [`hand`]: the MANO-format hand file;
//! - [`weights`]: the `partdex/1` model file (load, validate) and synthesised weights;
//! - [`synth`]: the deterministic weight synthesiser shared with the Python reference;
//! - [`rng`]: the random streams of SPEC §11 (noise, resampling);
//! - [`st`]: memory-mapped safetensors access shared by every file reader;
//! - [`inspect`]: the report behind `partdex-infer inspect`;
//! - [`ply`]: PLY point clouds with part masks;
//! - [`eval`]: the held-out evaluation behind `partdex-infer eval` (hand-mesh penetration, contact, part selection);
//! - [`error`]: typed load errors.

#![warn(missing_docs)]
// Numeric code indexes several arrays by one loop variable; iterator chains would obscure it.
#![allow(clippy::needless_range_loop)]

pub mod bank;
pub mod bench;
pub mod cli;
pub mod config;
pub mod diffusion;
pub mod engine;
pub mod error;
pub mod eval;
pub mod hand;
pub mod inspect;
pub mod ipc;
pub mod model;
pub mod par;
pub mod ply;
pub mod render;
pub mod rng;
pub mod select;
pub mod st;
pub mod synth;
pub mod weights;

pub use config::ModelConfig;
pub use error::LoadError;
pub use weights::{LoadOptions, ModelWeights};
