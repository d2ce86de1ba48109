//! Cleaning operations behind `nape-clean`.

mod intersect;
pub mod weld;

pub use intersect::{count_self_intersections, self_intersecting_faces};
pub use weld::{WeldReport, collapse_repeated_corners, weld_vertices};
