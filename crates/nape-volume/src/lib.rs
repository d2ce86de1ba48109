//! Volume meshes (to be written).
