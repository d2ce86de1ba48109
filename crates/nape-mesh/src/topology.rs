//! Edge and component topology of surface meshes (to be written).
