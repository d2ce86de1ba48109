//! Cleaning operations (to be written).
