//! Read-only numpy arrays over the world's particle memory, without a copy.

use nalgebra::Vector3;
use numpy::PyArray2;
use numpy::ndarray::ArrayView2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The `f64` coordinates of a run of points, without a copy.
fn flat(points: &[Vector3<f64>]) -> &[f64] {
    const _: () = assert!(std::mem::size_of::<Vector3<f64>>() == 3 * std::mem::size_of::<f64>());
    const _: () = assert!(std::mem::align_of::<Vector3<f64>>() == std::mem::align_of::<f64>());
    // SAFETY: nalgebra's `Matrix` is `repr(C)` over `ArrayStorage<f64, 3, 1>` (`[[f64; 3];
    // 1]`), so a `Vector3<f64>` is three contiguous `f64` without padding (asserted above).
    unsafe { std::slice::from_raw_parts(points.as_ptr().cast::<f64>(), 3 * points.len()) }
}

/// A read-only numpy `(n, 3)` array over `points`, memory of the world object `owner`,
/// which the array keeps alive as its base.
pub(crate) fn points<'py>(
    owner: &Bound<'py, PyAny>,
    points: &[Vector3<f64>],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let view = ArrayView2::from_shape((points.len(), 3), flat(points))
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    // SAFETY: the array borrows the world's particle storage and holds `owner` (the world)
    // as its base, so the memory outlives the array. The runtime allocates that storage
    // once in `World::new` and updates it in place, so it never moves
    // (tests/python/test_nape_py.py checks the address across steps). The array is made
    // read-only, and no Python code runs while a method mutates the world (they hold the
    // GIL), so no read races a write.
    let array = unsafe { PyArray2::borrow_from_array(&view, owner.clone()) };
    array.getattr("flags")?.setattr("writeable", false)?;
    Ok(array)
}
