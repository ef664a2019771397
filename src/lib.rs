//! # partdex
//!
//! On-robot inference runtime for PartDexTOG: task-oriented dexterous grasps from an object
//! point cloud, its part segmentation, the category and the task. See `README.md` for the quick
//! start and `docs/` for the project's specification: file formats and bounds
//! (`docs/FORMATS.md`), the model (`docs/MODEL.md`), random streams (`docs/DETERMINISM.md`), the
//! engine and its plausibility warnings (`docs/ENGINE.md`), input checks (`docs/INPUTS.md`), the
//! daemon's IPC contract (`docs/IPC.md`).
//!
//! The public API, one module per concept:
//! - [`engine`]: the engine, its request and response ([`engine::Request`],
//!   [`engine::Response`]), options, capacities and errors;
//! - [`files`]: the shipped default files and [`files::load_engine`];
//! - [`ply`] and [`object`]: point clouds with part masks, and a cloud as the object of
//!   requests;
//! - [`ipc`] (feature `ipc`): the daemon ([`ipc::server::serve`]) and its client
//!   ([`ipc::Client`]) over iceoryx2, the shared-memory layouts, the IPC root and clock;
//! - [`paths`] (feature `ipc`): the data directory and the daemon's config file;
//! - [`inspect`]: the report behind `partdex-infer inspect`;
//! - [`limits`]: every bound of a request, the capacities and the IPC layouts;
//! - [`error`] and [`escape`]: typed load errors, and text made safe for logs.
//!
//! The engine's inside is crate-private (public with the feature `internals`, which the
//! evaluation lab, the tests and the benchmarks use): `config` (network sizes and the tensor
//! list), `bank` (description embeddings), `hand` (the MANO-format hand), `weights`, `synth`
//! and `tensor_file` (model files), `rng` (the random streams of docs/DETERMINISM.md), `model`,
//! `diffusion`, `select` and `refine` (the network, the sampler, the consistency measure and
//! test-time refinement), `par` (the fixed worker pool).
//!
//! Features, one per audience: none (`partdex = { default-features = false }`) is the engine
//! alone, without iceoryx2, toml, clap or png; `ipc` adds the daemon and its client ([`ipc`],
//! [`paths`]); `cli` (default) the robot's binary `partdex-infer` (`src/bin/partdex-infer/`:
//! serve, once, inspect, reload, paths, ipc-layout, bench); `lab` the evaluation lab
//! `partdex-lab` (`src/bin/partdex-lab/`: eval, its meshes and physics).

#![warn(missing_docs)]
// Numeric code indexes several arrays by one loop variable; iterator chains would obscure it.
#![allow(clippy::needless_range_loop)]

/// Declares modules that are the engine's inside: `pub` with the feature `internals` (the
/// evaluation lab, the tests and the benchmarks reach into them), crate-private otherwise, so
/// that an integrator sees the small API below and nothing else.
macro_rules! internal {
    ($($(#[$m:meta])* mod $name:ident;)*) => {$(
        $(#[$m])* #[cfg(feature = "internals")] pub mod $name;
        $(#[$m])* #[cfg(not(feature = "internals"))] #[allow(dead_code, unused_imports)] pub(crate) mod $name;
    )*};
}

// The public API: the engine and its request/response, files and objects, the daemon and its
// client (feature `ipc`), errors, bounds, and the two helpers the binaries share.
pub mod engine;
pub mod error;
pub mod escape;
pub mod files;
pub mod inspect;
#[cfg(feature = "ipc")]
pub mod ipc;
pub mod limits;
pub mod object;
#[cfg(feature = "ipc")]
pub mod paths;
pub mod ply;

internal! {
    mod bank;
    mod config;
    mod diffusion;
    mod hand;
    mod model;
    mod par;
    mod refine;
    mod rng;
    mod select;
    mod synth;
    mod tensor_file;
    mod weights;
}

pub use error::LoadError;
pub use model::WeightStorage;
#[cfg(feature = "internals")]
pub use {
    config::ModelConfig,
    weights::{LoadOptions, ModelWeights},
};
