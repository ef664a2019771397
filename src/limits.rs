//! Every bound of a request, of an engine's capacities and of the shared-memory layouts, in one
//! place (docs/INPUTS.md). The engine checks requests and capacities against these; the IPC
//! layouts are sized by them; `serve` refuses an engine whose capacities do not fit the layouts.
//!
//! File bounds (PLY records, tensor sizes, configuration ranges) belong to their readers:
//! [`crate::ply`] and `crate::config::bounds`.

/// Parts a request can list: the part mask of a point is 16 bits, one per part.
pub const MAX_PARTS: usize = 16;
/// Longest category, task or part label the engine accepts (bytes of UTF-8).
pub const MAX_LABEL: usize = 63;
/// Largest |coordinate| of a request point (metres); beyond it a cloud is refused.
pub const MAX_COORD: f32 = 10.0;
/// Largest λ of the consistency measure (metres).
pub const MAX_LAMBDA: f32 = 1.0;

/// Largest worker thread count an engine may be built with (each thread gets its own scratch).
pub const MAX_THREADS: usize = 64;
/// Largest `max_points` capacity, and the PLY reader's vertex bound ([`crate::ply::MAX_VERTICES`]).
pub const MAX_POINTS_CAP: usize = 1 << 20;
/// Largest `max_samples` capacity.
pub const MAX_SAMPLES_CAP: usize = 1024;
/// Largest `max_candidates` capacity: each candidate keeps a grasp, a denoiser batch row and a
/// posed hand (V vertices) in memory.
pub const MAX_CANDIDATES_CAP: usize = 1024;

/// Points a shared-memory request holds.
pub const LAYOUT_POINTS: usize = 8192;
/// Samples per part a shared-memory request may ask for.
pub const LAYOUT_SAMPLES: usize = 8;
/// Candidates a shared-memory response holds.
pub const LAYOUT_CANDIDATES: usize = 64;
/// Hand vertices a shared-memory response holds (MANO's 778).
pub const LAYOUT_VERTS: usize = 778;
/// Bytes of a label in shared memory (UTF-8, NUL-terminated: at most 31 bytes of text).
pub const LAYOUT_LABEL_BYTES: usize = 32;

/// Grouped rows per tile of a point encoder's MLP (`crate::model::encoder`): its activations
/// stay in cache; the workspace size of `crate::config` counts two such tiles.
pub const TILE_ROWS: usize = 512;
