//! Same options, same phantom; different seeds, different anatomy.

mod common;

use nape_phantom::{MAX_RESOLUTION, PhantomError, PhantomOptions, Variation, generate};

#[test]
fn same_options_give_identical_phantoms() {
    let opts = PhantomOptions {
        resolution: 1,
        seed: 11,
        dirty: false,
    };
    let again = generate(&opts).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(&again, common::varied());
    let dirty = generate(&PhantomOptions {
        resolution: 1,
        seed: 0,
        dirty: true,
    })
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(&dirty, common::dirty());
}

#[test]
fn seeds_vary_the_anatomy_and_seed_zero_is_canonical() {
    let a = common::canonical();
    let b = common::varied();
    assert_eq!(a.variation, Variation::CANONICAL);
    assert_ne!(b.variation, Variation::CANONICAL);
    let differs = a
        .parts
        .iter()
        .zip(&b.parts)
        .filter(|(x, y)| x.mesh.positions != y.mesh.positions)
        .count();
    assert_eq!(
        differs,
        a.parts.len(),
        "every part should move with the variation"
    );
    assert_eq!(
        a.parts.iter().map(|p| &p.stem).collect::<Vec<_>>(),
        b.parts.iter().map(|p| &p.stem).collect::<Vec<_>>()
    );
}

#[test]
fn resolution_scales_the_triangle_count() {
    let coarse: usize = common::canonical()
        .parts
        .iter()
        .map(|p| p.mesh.face_count())
        .sum();
    let default: usize = common::default_res()
        .parts
        .iter()
        .map(|p| p.mesh.face_count())
        .sum();
    let ratio = default as f64 / coarse as f64;
    assert!(
        (1.6..2.5).contains(&ratio),
        "resolution 2 has {ratio:.2} times the triangles of resolution 1"
    );
}

#[test]
fn resolution_out_of_range_is_an_error() {
    for resolution in [0, MAX_RESOLUTION + 1] {
        let e = generate(&PhantomOptions {
            resolution,
            seed: 0,
            dirty: false,
        });
        assert_eq!(e, Err(PhantomError::Resolution { resolution }));
    }
    let msg = PhantomError::Resolution { resolution: 0 }.to_string();
    assert!(msg.contains('0') && !msg.ends_with('.'), "{msg}");
}
