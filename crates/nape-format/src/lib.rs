//! The baked nape model file format (`.nape`): types, a deterministic writer and a
//! validating reader.
//!
//! A `.nape` file is a [safetensors](https://github.com/huggingface/safetensors) file: an
//! 8-byte little-endian header length, a JSON header, then raw little-endian arrays, each
//! aligned to its element size from the file start so that a runtime can map the file and use
//! the arrays in place. Our manifest and everything that is not an array (names, roles, the
//! scene name, provenance) is one JSON document under the `__metadata__` key `nape`. The full
//! specification, with every tensor name, dtype and shape, is `docs/baked-format.md`.
//!
//! ```
//! use nape_format::{Model, read, write};
//! let model = Model::default();
//! let bytes = write(&model).expect("an empty model is valid");
//! assert_eq!(read(&bytes).expect("reads back"), model);
//! ```

mod codec;
mod error;
mod model;
pub mod sample;
mod validate;

#[cfg(test)]
mod tests;

#[doc(hidden)]
pub use codec::write_unvalidated;
pub use codec::{
    CURRENT_VERSION, Conventions, DigestStatus, FORMAT_NAME, FormatVersion, MAX_HEADER_LEN,
    METADATA_KEY, Manifest, ReadOptions, Units, VERSION_MAJOR, VERSION_MINOR, read, read_file,
    read_unchecked, read_with, read_with_manifest, write, write_file,
};
pub use error::FormatError;
pub use model::*;
pub use validate::UNIT_TOLERANCE;
