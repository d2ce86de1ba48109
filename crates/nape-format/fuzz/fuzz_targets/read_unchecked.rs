//! Fuzzes `nape_format::read_unchecked`, the path `nape-check` reads files with (no digest
//! enforcement, no `Model::validate`): it must never panic nor allocate beyond a small
//! multiple of the input, and whatever it decodes — NaN, indices out of range and all — must
//! encode again with `write_unvalidated` and decode to the same bits.

#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok((model, _, _)) = nape_format::read_unchecked(data) {
        let bytes =
            nape_format::write_unvalidated(&model).expect("a model that decoded encodes again");
        let (back, _, status) = nape_format::read_unchecked(&bytes).expect("what we encode decodes");
        assert_eq!(status, nape_format::DigestStatus::Match);
        // Debug output compares floats bit for bit (NaN == NaN, -0.0 != 0.0).
        assert_eq!(format!("{back:?}"), format!("{model:?}"));
    }
});
