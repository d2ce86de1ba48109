//! The raw C ABI of `shim/tetgen_shim.cpp`. Everything here is unsafe to call; the safe
//! wrapper is [`crate::tetrahedralize`].

use std::os::raw::{c_char, c_double, c_int};

/// Input arrays for one run (borrowed; the shim copies them into TetGen's own structures).
#[repr(C)]
pub(crate) struct NapeTetInput {
    pub points: *const c_double,
    pub n_points: c_int,
    pub facet_sizes: *const c_int,
    pub facet_corners: *const c_int,
    pub facet_markers: *const c_int,
    pub n_facets: c_int,
    pub holes: *const c_double,
    pub n_holes: c_int,
    pub regions: *const c_double,
    pub n_regions: c_int,
}

/// Output arrays, allocated with `malloc` by the shim and released by [`nape_tet_free`].
#[repr(C)]
pub(crate) struct NapeTetOutput {
    pub points: *mut c_double,
    pub n_points: c_int,
    pub tets: *mut c_int,
    pub n_tets: c_int,
    pub tet_attributes: *mut c_double,
    pub n_tet_attributes: c_int,
    pub faces: *mut c_int,
    pub face_markers: *mut c_int,
    pub n_faces: c_int,
}

impl NapeTetOutput {
    /// An output with every pointer null, as the shim expects before a run.
    pub(crate) fn empty() -> Self {
        NapeTetOutput {
            points: std::ptr::null_mut(),
            n_points: 0,
            tets: std::ptr::null_mut(),
            n_tets: 0,
            tet_attributes: std::ptr::null_mut(),
            n_tet_attributes: 0,
            faces: std::ptr::null_mut(),
            face_markers: std::ptr::null_mut(),
            n_faces: 0,
        }
    }
}

unsafe extern "C" {
    /// Runs TetGen with `switches` on `input`, filling `output`. Returns 0 on success, TetGen's
    /// thrown code, or a negative shim code (see the C++ source).
    pub(crate) fn nape_tet_run(
        switches: *const c_char,
        input: *const NapeTetInput,
        output: *mut NapeTetOutput,
    ) -> c_int;

    /// Frees the arrays of an output filled by [`nape_tet_run`] and nulls its pointers.
    pub(crate) fn nape_tet_free(output: *mut NapeTetOutput);
}
