//! Quantities with units in the rig tables (`"0.2 kg"`, `"40 N"`, `"6000 N/m"`, `"10 deg"`),
//! converted to SI: nape-mesh's quantity parser.

pub use nape_mesh::quantity::{Kind, parse};
