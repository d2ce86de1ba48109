//! An anchor table that stores each distinct anchor once.

use std::collections::HashMap;

use nape_format::Anchor;

/// The model's anchors, each distinct anchor stored once (keyed by its exact bits), in first-use order.
#[derive(Debug, Default)]
pub struct Anchors {
    list: Vec<Anchor>,
    index: HashMap<Vec<u64>, u32>,
}

impl Anchors {
    fn key(a: &Anchor) -> Vec<u64> {
        let bits = |p: &[f64]| p.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
        let mut k = vec![u64::from(a.tag())];
        match a {
            Anchor::World { point } => k.extend(bits(point)),
            Anchor::Rigid { body, point } => {
                k.push(u64::from(*body));
                k.extend(bits(point));
            }
            Anchor::FeElement {
                fe_body,
                element,
                weights,
            } => {
                k.extend([u64::from(*fe_body), u64::from(*element)]);
                k.extend(bits(weights));
            }
            Anchor::FeNode { fe_body, node } => k.extend([u64::from(*fe_body), u64::from(*node)]),
            Anchor::SkinVertex { vertex } => k.push(u64::from(*vertex)),
        }
        k
    }

    /// Adds `a` (or finds it) and returns its index.
    pub fn add(&mut self, a: Anchor) -> u32 {
        let key = Anchors::key(&a);
        if let Some(&i) = self.index.get(&key) {
            return i;
        }
        let i = self.list.len() as u32;
        self.list.push(a);
        self.index.insert(key, i);
        i
    }
}

impl Anchors {
    /// The anchors in first-use order.
    pub fn into_list(self) -> Vec<Anchor> {
        self.list
    }
}
