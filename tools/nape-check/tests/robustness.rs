//! `check_bytes` on hostile input: random flips in the data section of the sample decode
//! (with a digest mismatch) into models with indices out of range, NaN, negative masses,
//! bad tags...; the check must never panic and must report the digest.

use nape_check::{CheckOptions, Invariant, check_bytes};
use nape_format::sample::sample_model;
use nape_format::write;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn flipped_data_bytes_never_panic(
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..12),
    ) {
        let mut bytes = write(&sample_model()).expect("writes");
        let header_len = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
        let data = 8 + header_len;
        let n = bytes.len() - data;
        let mut changed = false;
        for (at, x) in &flips {
            let i = data + at.index(n);
            changed |= *x != 0;
            bytes[i] ^= x;
        }
        if let Ok(report) = check_bytes(&bytes, &CheckOptions::default()) {
            // Flips can cancel out; otherwise the content changed.
            if changed && report.ok {
                prop_assert_eq!(bytes, write(&sample_model()).expect("writes"));
            }
            if !report.ok {
                prop_assert!(report.violation_count > 0);
            }
            let _ = report.to_json();
            let _ = report.human();
            prop_assert!(report.summary(Invariant::Digest).is_some());
        }
    }
}
