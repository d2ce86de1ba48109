//! The nape runtime behind a C ABI (docs/embedding.md).
//!
//! A C program loads a baked model (`nape_model_load_file`, `nape_model_load_bytes`), makes
//! a world of it (`nape_world_new`), drives it (`nape_world_set_joint_values`,
//! `nape_world_set_activation`), steps it (`nape_world_step`) and reads its state into its
//! own buffers (`nape_world_skin_positions`, `nape_world_body_poses`, `nape_world_fe_nodes`,
//! with size queries) or through borrowed pointers (`nape_world_fe_nodes_borrow`). Every
//! call returns a [`NapeStatus`]; a failure leaves a message for `nape_last_error` (per
//! thread). No panic crosses the boundary: each entry point catches it and returns
//! `NAPE_STATUS_PANIC`.
//!
//! The header `include/nape.h` is generated from this crate by cbindgen
//! (`tests/header.rs` fails when it is out of date; `NAPE_BLESS=1` rewrites it).
//!
//! From Rust, [`state_digest`] gives the same digest as `nape_state_digest` on a
//! [`nape_runtime::World`] stepped directly.

mod digest;
// The C ABI dereferences the caller's raw pointers and exports unmangled symbols, which
// needs `unsafe`; the workspace denies it elsewhere. Every unsafe block in this module
// states the contract it relies on.
#[allow(unsafe_code)]
mod ffi;

pub use digest::{Fnv1a, state_digest};
pub use ffi::*;

// Thread safety as docs/embedding.md states it: a world may move to another thread
// (`World: Send`), a model may be read from several threads at once (`Model: Sync`).
const _: fn() = || {
    fn send<T: Send>() {}
    fn sync<T: Sync>() {}
    send::<nape_runtime::World>();
    send::<NapeWorld>();
    sync::<NapeModel>();
};
