//! The state digest: one 64-bit number that changes when any simulated position changes by
//! a single bit, so that the C, Python and Rust frontends can be compared bit for bit.
//!
//! # Definition
//! FNV-1a 64 (offset basis `0xcbf29ce484222325`, prime `0x100000001b3`; for every byte
//! `h = (h ^ byte) * prime`, wrapping) over the little-endian bytes of these `f64` values, in
//! this order:
//! 1. every skin vertex (`World::skin_positions`, model order): `x, y, z`;
//! 2. every FE node, FE body by FE body in model order, nodes in order: `x, y, z`;
//! 3. every rigid body's frame pose in the world (`World::body_pose`), bodies in model
//!    order: translation `x, y, z`, then the rotation quaternion `w, x, y, z`.
//!
//! Nothing else enters (no counts, no time, no velocities). `docs/embedding.md` repeats
//! this; `tests/c/flexion_digest.c` and `tests/python/test_nape_py.py` implement it again.

use nape_runtime::World;

use crate::NapeCounts;

/// FNV-1a 64 offset basis.
const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
/// FNV-1a 64 prime.
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

/// An FNV-1a 64 hash being fed `f64` values.
#[derive(Clone, Copy, Debug)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a(FNV_OFFSET)
    }
}

impl Fnv1a {
    /// Feeds the 8 little-endian bytes of `value`'s bits.
    pub fn f64(&mut self, value: f64) {
        for byte in value.to_bits().to_le_bytes() {
            self.0 = (self.0 ^ u64::from(byte)).wrapping_mul(FNV_PRIME);
        }
    }

    /// Feeds every value of `values` in order.
    pub fn f64s(&mut self, values: &[f64]) {
        values.iter().for_each(|&v| self.f64(v));
    }

    /// The hash of everything fed so far.
    pub fn finish(&self) -> u64 {
        self.0
    }
}

/// The state digest (module documentation) of `world`, a world of a model of sizes
/// `counts` ([`NapeCounts::of`]).
///
/// # Panics
/// When `counts` has more bodies or FE bodies than the world (the runtime's accessors
/// index).
pub fn state_digest(world: &World, counts: &NapeCounts) -> u64 {
    let mut skin = Vec::new();
    world.skin_positions(&mut skin);
    let mut h = Fnv1a::default();
    for v in &skin {
        h.f64s(v);
    }
    for f in 0..counts.fe_bodies {
        for n in world.fe_nodes(f) {
            h.f64s(&[n.x, n.y, n.z]);
        }
    }
    for b in 0..counts.bodies {
        let pose = world.body_pose(b);
        h.f64s(&pose.translation);
        h.f64s(&pose.rotation);
    }
    h.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_matches_the_published_test_vectors() {
        // FNV-1a 64 of "" is the offset basis; of "a" it is 0xaf63dc4c8601ec8c (the
        // reference values of the FNV specification). Feed bytes through the same loop.
        let mut h = Fnv1a::default();
        assert_eq!(h.finish(), 0xcbf2_9ce4_8422_2325);
        h.0 = (h.0 ^ u64::from(b'a')).wrapping_mul(FNV_PRIME);
        assert_eq!(h.finish(), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn every_bit_of_a_value_changes_the_digest() {
        let mut base = Fnv1a::default();
        base.f64(1.0);
        let mut next = Fnv1a::default();
        next.f64(f64::from_bits(1.0f64.to_bits() + 1));
        assert_ne!(base.finish(), next.finish());
        // Signed zeros differ in their bits, so they differ in the digest.
        let (mut pz, mut nz) = (Fnv1a::default(), Fnv1a::default());
        pz.f64(0.0);
        nz.f64(-0.0);
        assert_ne!(pz.finish(), nz.finish());
    }

    #[test]
    fn the_digest_of_the_sample_model_changes_when_it_steps() {
        let model = nape_format::sample::sample_model();
        let mut world = World::new(&model, nape_runtime::Options::default()).expect("world");
        let counts = NapeCounts::of(&model);
        let rest = state_digest(&world, &counts);
        assert_eq!(rest, state_digest(&world, &counts));
        world.step(1.0 / 60.0).expect("step");
        assert_ne!(rest, state_digest(&world, &counts));
    }
}
