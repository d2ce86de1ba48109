//! Read speed on the largest BodyParts3D file.
fn main() {}
