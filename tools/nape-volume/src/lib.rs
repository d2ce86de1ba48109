//! The TetGen half of `nape-volume`: tetrahedralization of a clean closed surface
//! ([`tetrahedralize`]), with TetGen optionally run in a child process ([`TetRunner`]).
//!
//! It is a library target of the tool (not part of the `nape-volume` library crate) so that
//! only `tetgen-sys` and this tool carry TetGen's AGPL-3.0-or-later; the benchmarks and tests
//! of the tool use it directly.

pub mod tet;

pub use tet::{TetError, TetOptions, TetOutcome, TetRunner, tetrahedralize};
