//! The MANO-format hand (docs/MODEL.md, "Hand model"): the file's arrays, loaded and validated.
//!
//! The same reader takes the shipped stand-in (`weights/hand-standin-right.safetensors`) and a
//! user's converted MANO file (`tools/convert_mano.py`). All arrays are kept f32, row-major, in
//! the file's layout.

mod mano;
pub mod lbs;
pub use mano::*;

