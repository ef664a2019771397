//! # partdex
//!
//! On-robot inference runtime for PartDexTOG: task-oriented dexterous grasps from an object
//! point cloud, its part segmentation, the category and the task. See `README.md` for the quick
//! start and `docs/` for the project's specification: file formats and bounds
//! (`docs/FORMATS.md`), the model (`docs/MODEL.md`), random streams (`docs/DETERMINISM.md`), the
//! engine and its plausibility warnings (`docs/ENGINE.md`), input checks (`docs/INPUTS.md`), the
//! daemon's IPC contract (`docs/IPC.md`).
//!
//! Modules, one per concept:
//! - [`config`]: network sizes, their bounds, and the tensor list they imply;
//! - [`bank`]: the description-embedding bank;
//! - [`hand`]: the MANO-format hand file;
//! - [`weights`]: the `partdex/1` model file (load, validate) and synthesised weights;
//! - [`synth`]: the deterministic weight synthesiser shared with the Python reference;
//! - [`rng`]: the random streams of `docs/DETERMINISM.md` (noise, resampling);
//! - [`tensor_file`]: memory-mapped safetensors access shared by every file reader;
//! - [`inspect`]: the report behind `partdex-infer inspect` (a file's metadata, tensors, validity);
//! - [`ply`]: PLY point clouds with part masks (streamed, bounded);
//! - [`object`]: a PLY cloud as the object of grasp requests (the request-from-PLY helper);
//! - [`files`]: the shipped default files and loading an engine from files;
//! - [`paths`]: the data directory, where model, bank and hand come from, the daemon's config file;
//! - [`model`], [`diffusion`], [`select`], [`engine`]: the network, the sampler, the
//!   consistency measure and the request path;
//! - [`refine`]: test-time refinement of the posed hands (penetration, contact, prior, joint
//!   limits; analytic Jacobians, faer solves) and their physical measures;
//! - [`par`]: the fixed worker pool and the primitive the engine splits its work with
//!   ([`par::for_each_share`]);
//! - [`limits`]: every bound of a request, the capacities and the IPC layouts;
//! - [`ipc`]: the daemon and the client over iceoryx2;
//! - [`error`]: typed load errors;
//! - [`escape`]: text from requests and files made safe for logs and status texts.
//!
//! Features, one per audience: none (`partdex = { default-features = false }`) is the engine
//! alone, without iceoryx2, toml, clap or png; `ipc` adds the daemon and its client ([`ipc`],
//! [`paths`]); `cli` (default) the robot's binary `partdex-infer` (`src/bin/partdex-infer/`:
//! serve, once, inspect, reload, paths, ipc-layout, bench); `lab` the evaluation lab
//! `partdex-lab` (`src/bin/partdex-lab/`: eval, its meshes and physics).

#![warn(missing_docs)]
// Numeric code indexes several arrays by one loop variable; iterator chains would obscure it.
#![allow(clippy::needless_range_loop)]

pub mod bank;
pub mod config;
pub mod diffusion;
pub mod engine;
pub mod error;
pub mod escape;
pub mod files;
pub mod hand;
pub mod inspect;
#[cfg(feature = "ipc")]
pub mod ipc;
pub mod limits;
pub mod model;
pub mod object;
pub mod par;
#[cfg(feature = "ipc")]
pub mod paths;
pub mod ply;
pub mod refine;
pub mod rng;
pub mod select;
pub mod synth;
pub mod tensor_file;
pub mod weights;

pub use config::ModelConfig;
pub use error::LoadError;
pub use weights::{LoadOptions, ModelWeights};
