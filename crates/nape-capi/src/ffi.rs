//! The `extern "C"` entry points. Every one checks its pointers, runs its body inside
//! `catch_unwind` and returns a [`NapeStatus`]; failures leave a message for
//! [`nape_last_error`].

use std::cell::RefCell;
use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::time::Instant;

use nalgebra::Vector3;
use nape_runtime::{Integrator, Options, RuntimeError, World};

use crate::state_digest;

/// What a call did. `NAPE_STATUS_OK` is 0; every other value is a failure whose message
/// [`nape_last_error`] returns.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NapeStatus {
    /// Success.
    Ok = 0,
    /// A required pointer argument was NULL.
    NullPointer = 1,
    /// An argument is out of range: an index, a non-finite value, an activation outside
    /// [0, 1], a time step that is not positive, a path that is not UTF-8.
    InvalidArgument = 2,
    /// The caller's buffer is smaller than the data; `required` says how many values.
    BufferTooSmall = 3,
    /// The model file could not be read (missing, unreadable).
    Io = 4,
    /// The bytes are not a valid `.nape` model (docs/baked-format.md).
    Format = 5,
    /// The runtime refuses the model (valid file, but it cannot be simulated).
    Model = 6,
    /// A step failed (unstable, not finite, unconverged, inverted elements); the world is
    /// left at the state before the step.
    StepFailed = 7,
    /// A panic inside nape was caught. A world that panicked is poisoned: every later
    /// call on it returns `NAPE_STATUS_POISONED`.
    Panic = 8,
    /// The world panicked in an earlier call and can only be freed.
    Poisoned = 9,
}

/// The loaded model: immutable, shareable between threads. Create it with
/// [`nape_model_load_file`] or [`nape_model_load_bytes`], free it with [`nape_model_free`].
pub struct NapeModel {
    model: nape_format::Model,
    counts: NapeCounts,
    /// NUL-terminated names by group, for [`nape_model_name`].
    names: [Vec<CString>; 4],
}

/// A simulated world: one model's state, stepped by [`nape_world_step`]. Create it with
/// [`nape_world_new`], free it with [`nape_world_free`]. One thread at a time.
pub struct NapeWorld {
    world: World,
    counts: NapeCounts,
    /// Scratch for [`World::skin_positions`].
    skin: Vec<[f64; 3]>,
    /// Set when a call panicked: the world's state may be half-updated.
    poisoned: bool,
}

/// The sizes of a model (and of its worlds).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NapeCounts {
    /// Rigid bodies (every body has a pose).
    pub bodies: usize,
    /// Joints.
    pub joints: usize,
    /// Actuators.
    pub actuators: usize,
    /// FE bodies.
    pub fe_bodies: usize,
    /// FE nodes over every FE body.
    pub fe_nodes: usize,
    /// Skin vertices (simulated and carried).
    pub skin_vertices: usize,
}

/// A group of named model items, for [`nape_model_name`].
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NapeGroup {
    /// Rigid bodies.
    Body = 0,
    /// Joints.
    Joint = 1,
    /// Actuators.
    Actuator = 2,
    /// FE bodies.
    FeBody = 3,
}

/// The time integrator ([`NapeOptions::integrator`]).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NapeIntegrator {
    /// Backward Euler (the default: robust on the baked necks).
    BackwardEuler = 0,
    /// Trapezoidal (Newmark γ = 1/2, β = 1/4; the paper's).
    Trapezoidal = 1,
    /// BDF2: second order, damps unresolved frequencies like backward Euler.
    Bdf2 = 2,
}

/// Stepping options; [`nape_options_default`] fills the runtime's defaults.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NapeOptions {
    /// The integrator.
    pub integrator: NapeIntegrator,
    /// Extra Newton iterations after the first linearized solve (0: one solve per step).
    pub newton_iterations: usize,
    /// Threads for the FE evaluation and the factorization (1: sequential).
    pub threads: usize,
    /// Whether an inverted FE element fails the step.
    pub fail_on_inversion: bool,
    /// Speed above which a step fails as unstable, m/s.
    pub max_speed: f64,
    /// Every FE piece as a rigid frame plus this many lowest vibration modes (0: the full
    /// corotated FE model; docs/runtime.md, "Reduced FE pieces").
    pub reduced_modes: usize,
    /// With `reduced_modes`, only pieces of at least this many nodes are reduced; the smaller
    /// ones stay full FE (0: every piece).
    pub reduced_min_nodes: usize,
}

/// Kinetic and potential energy at the last evaluation, J.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NapeEnergy {
    /// `½ vᵀ M v`.
    pub kinetic: f64,
    /// Springs, FE strain, passive actuators, gravity.
    pub potential: f64,
}

/// What a step did (a subset of the runtime's `StepReport`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NapeStepReport {
    /// Simulated time after the step, s.
    pub time: f64,
    /// Linearized solves made.
    pub solves: usize,
    /// Numeric factorizations made.
    pub factorizations: usize,
    /// Joint-limit rows active at the end of the step.
    pub active_limits: usize,
    /// FE elements inverted at the last evaluation.
    pub inverted_elements: usize,
    /// Energy at the last evaluation.
    pub energy: NapeEnergy,
    /// Seconds spent evaluating forces and assembling.
    pub assemble_seconds: f64,
    /// Seconds spent in numeric factorizations.
    pub factor_seconds: f64,
    /// Seconds spent in the linear solves.
    pub solve_seconds: f64,
    /// Wall seconds of the runtime's step itself (inside this call, without the ABI's own
    /// work): what a Rust caller of `World::step` would have waited.
    pub step_seconds: f64,
}

/// A failure: its status and message.
struct Failure {
    status: NapeStatus,
    message: String,
}

impl Failure {
    fn new(status: NapeStatus, message: impl Into<String>) -> Self {
        Failure {
            status,
            message: message.into(),
        }
    }
}

impl NapeCounts {
    /// The sizes of `model`.
    pub fn of(model: &nape_format::Model) -> NapeCounts {
        NapeCounts {
            bodies: model.bodies.len(),
            joints: model.joints.len(),
            actuators: model.actuators.len(),
            fe_bodies: model.fe_bodies.len(),
            fe_nodes: model.fe_bodies.iter().map(|f| f.nodes.len()).sum(),
            skin_vertices: model.skin.vertices.len(),
        }
    }
}

impl From<RuntimeError> for Failure {
    fn from(e: RuntimeError) -> Self {
        let status = match e {
            RuntimeError::Input(_) => NapeStatus::InvalidArgument,
            RuntimeError::Format(_)
            | RuntimeError::Unsupported(_)
            | RuntimeError::Element { .. } => NapeStatus::Model,
            _ => NapeStatus::StepFailed,
        };
        Failure::new(status, e.to_string())
    }
}

thread_local! {
    /// The message of the last failed call on this thread.
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn set_last_error(message: &str) {
    // A message never holds NUL bytes from nape, but a path could: replace them.
    let c = CString::new(message.replace('\0', "\u{FFFD}")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = c);
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    let what = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown payload".into());
    format!("internal error (panic caught at the C boundary): {what}")
}

/// Runs `body` with panics caught, turning its outcome into a status (and a message).
fn guard(body: impl FnOnce() -> Result<(), Failure>) -> NapeStatus {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => NapeStatus::Ok,
        Ok(Err(f)) => {
            set_last_error(&f.message);
            f.status
        }
        Err(payload) => {
            set_last_error(&panic_message(payload.as_ref()));
            NapeStatus::Panic
        }
    }
}

fn null(what: &str) -> Failure {
    Failure::new(NapeStatus::NullPointer, format!("{what} is NULL"))
}

/// Runs `body` on a world, refusing a poisoned one and poisoning it when `body` panics.
///
/// # Safety
/// `world` is NULL or a live pointer from [`nape_world_new`], used by no other thread now.
unsafe fn with_world(
    world: *mut NapeWorld,
    body: impl FnOnce(&mut NapeWorld) -> Result<(), Failure>,
) -> NapeStatus {
    // SAFETY: the caller passes NULL or a live, unshared world (the functions' contract).
    let Some(w) = (unsafe { world.as_mut() }) else {
        set_last_error("world is NULL");
        return NapeStatus::NullPointer;
    };
    if w.poisoned {
        set_last_error("the world panicked in an earlier call and can only be freed");
        return NapeStatus::Poisoned;
    }
    let status = guard(|| body(w));
    if status == NapeStatus::Panic {
        // SAFETY: as above; the closure's borrow ended with the unwind.
        if let Some(w) = unsafe { world.as_mut() } {
            w.poisoned = true;
        }
    }
    status
}

/// Copies `values` into the caller's buffer `out` of `capacity` values, after telling
/// `required` how many there are. `out` may be NULL with `capacity` 0 (a size query).
///
/// # Safety
/// `out` is NULL or valid for `capacity` writes; `required` is NULL or valid for one.
unsafe fn copy_out(
    values: impl ExactSizeIterator<Item = f64>,
    out: *mut f64,
    capacity: usize,
    required: *mut usize,
) -> Result<(), Failure> {
    let n = values.len();
    if !required.is_null() {
        // SAFETY: non-NULL `required` points to a writable size_t (contract).
        unsafe { required.write(n) };
    }
    if out.is_null() {
        return if capacity == 0 {
            Ok(())
        } else {
            Err(null("out (with a non-zero capacity)"))
        };
    }
    if capacity < n {
        return Err(Failure::new(
            NapeStatus::BufferTooSmall,
            format!("buffer holds {capacity} values, {n} are needed"),
        ));
    }
    // SAFETY: `out` is valid for `capacity >= n` writes (contract, checked above).
    let dst = unsafe { std::slice::from_raw_parts_mut(out, n) };
    dst.iter_mut().zip(values).for_each(|(d, v)| *d = v);
    Ok(())
}

/// Writes `value` through the out-pointer `out` (named `what` in the error).
///
/// # Safety
/// `out` is NULL or valid for one write.
unsafe fn write_out<T>(out: *mut T, what: &str, value: T) -> Result<(), Failure> {
    if out.is_null() {
        return Err(null(what));
    }
    // SAFETY: non-NULL and valid for one write (contract).
    unsafe { out.write(value) };
    Ok(())
}

/// The `f64` coordinates of a run of points, without a copy.
fn flat(points: &[Vector3<f64>]) -> &[f64] {
    const _: () = assert!(std::mem::size_of::<Vector3<f64>>() == 3 * std::mem::size_of::<f64>());
    const _: () = assert!(std::mem::align_of::<Vector3<f64>>() == std::mem::align_of::<f64>());
    // SAFETY: nalgebra's `Matrix` is `repr(C)` over `ArrayStorage<f64, 3, 1>`, a
    // `[[f64; 3]; 1]`: a `Vector3<f64>` is three contiguous `f64` without padding (size
    // and alignment asserted above), so `points` is `3 * len` initialised `f64`s borrowed
    // for the same lifetime.
    unsafe { std::slice::from_raw_parts(points.as_ptr().cast::<f64>(), 3 * points.len()) }
}

fn index(i: usize, len: usize, what: &str) -> Result<usize, Failure> {
    if i < len {
        Ok(i)
    } else {
        Err(Failure::new(
            NapeStatus::InvalidArgument,
            format!("{what} {i} does not exist (the model has {len})"),
        ))
    }
}

fn new_model(model: nape_format::Model) -> Box<NapeModel> {
    let cstrings = |names: Vec<&str>| -> Vec<CString> {
        names
            .into_iter()
            .map(|n| CString::new(n.replace('\0', "\u{FFFD}")).unwrap_or_default())
            .collect()
    };
    let names = [
        cstrings(model.bodies.iter().map(|b| b.name.as_str()).collect()),
        cstrings(model.joints.iter().map(|j| j.name.as_str()).collect()),
        cstrings(model.actuators.iter().map(|a| a.name.as_str()).collect()),
        cstrings(model.fe_bodies.iter().map(|f| f.name.as_str()).collect()),
    ];
    Box::new(NapeModel {
        counts: NapeCounts::of(&model),
        model,
        names,
    })
}

fn format_failure(e: nape_format::FormatError, source: &str) -> Failure {
    match e {
        nape_format::FormatError::Io { .. } => Failure::new(NapeStatus::Io, e.to_string()),
        _ => Failure::new(NapeStatus::Format, format!("{source}: {e}")),
    }
}

// ---------------------------------------------------------------------------- general

/// The nape-capi version, a static NUL-terminated string such as `"0.1.0"`.
#[unsafe(no_mangle)]
pub extern "C" fn nape_version() -> *const c_char {
    static VERSION: &CStr =
        match CStr::from_bytes_with_nul(concat!(env!("CARGO_PKG_VERSION"), "\0").as_bytes()) {
            Ok(v) => v,
            Err(_) => c"unknown",
        };
    VERSION.as_ptr()
}

/// The message of the last failed call on the calling thread ("" before any failure), a
/// NUL-terminated UTF-8 string owned by nape. It stays valid until the next failing call
/// on the same thread; copy it to keep it. Successful calls leave it unchanged.
#[unsafe(no_mangle)]
pub extern "C" fn nape_last_error() -> *const c_char {
    // The CString lives in this thread's slot until a later failure replaces it.
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}

/// A static NUL-terminated name of a status, such as `"NAPE_STATUS_STEP_FAILED"`.
#[unsafe(no_mangle)]
pub extern "C" fn nape_status_name(status: NapeStatus) -> *const c_char {
    match status {
        NapeStatus::Ok => c"NAPE_STATUS_OK",
        NapeStatus::NullPointer => c"NAPE_STATUS_NULL_POINTER",
        NapeStatus::InvalidArgument => c"NAPE_STATUS_INVALID_ARGUMENT",
        NapeStatus::BufferTooSmall => c"NAPE_STATUS_BUFFER_TOO_SMALL",
        NapeStatus::Io => c"NAPE_STATUS_IO",
        NapeStatus::Format => c"NAPE_STATUS_FORMAT",
        NapeStatus::Model => c"NAPE_STATUS_MODEL",
        NapeStatus::StepFailed => c"NAPE_STATUS_STEP_FAILED",
        NapeStatus::Panic => c"NAPE_STATUS_PANIC",
        NapeStatus::Poisoned => c"NAPE_STATUS_POISONED",
    }
    .as_ptr()
}

// ---------------------------------------------------------------------------- models

/// Loads and validates a `.nape` file (docs/baked-format.md) into `*out`.
///
/// On failure `*out` is set to NULL: `NAPE_STATUS_IO` (cannot read the file),
/// `NAPE_STATUS_FORMAT` (not a valid model; the message names the file and the problem).
///
/// # Safety
/// `path` is NULL or a NUL-terminated string (UTF-8 or, on Unix, any bytes); `out` is NULL
/// or valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_model_load_file(
    path: *const c_char,
    out: *mut *mut NapeModel,
) -> NapeStatus {
    guard(|| {
        // SAFETY: NULL or valid for one write (contract).
        unsafe { write_out(out, "out", std::ptr::null_mut())? };
        if path.is_null() {
            return Err(null("path"));
        }
        // SAFETY: non-NULL and NUL-terminated (contract).
        let bytes = unsafe { CStr::from_ptr(path) }.to_bytes();
        let path = path_from_bytes(bytes)?;
        let model = nape_format::read_file(&path)
            .map_err(|e| format_failure(e, &path.display().to_string()))?;
        // SAFETY: as above.
        unsafe { out.write(Box::into_raw(new_model(model))) };
        Ok(())
    })
}

#[cfg(unix)]
fn path_from_bytes(bytes: &[u8]) -> Result<PathBuf, Failure> {
    use std::os::unix::ffi::OsStrExt;
    Ok(PathBuf::from(std::ffi::OsStr::from_bytes(bytes)))
}

#[cfg(not(unix))]
fn path_from_bytes(bytes: &[u8]) -> Result<PathBuf, Failure> {
    std::str::from_utf8(bytes)
        .map(PathBuf::from)
        .map_err(|_| Failure::new(NapeStatus::InvalidArgument, "path is not UTF-8"))
}

/// Loads and validates a model from the `len` bytes at `data` (a whole `.nape` file) into
/// `*out`. nape copies what it needs: `data` may be freed when the call returns.
///
/// On failure `*out` is set to NULL (`NAPE_STATUS_FORMAT`).
///
/// # Safety
/// `data` is NULL or valid for `len` reads; `out` is NULL or valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_model_load_bytes(
    data: *const u8,
    len: usize,
    out: *mut *mut NapeModel,
) -> NapeStatus {
    guard(|| {
        // SAFETY: NULL or valid for one write (contract).
        unsafe { write_out(out, "out", std::ptr::null_mut())? };
        if data.is_null() {
            return Err(null("data"));
        }
        // SAFETY: non-NULL and valid for `len` reads (contract).
        let bytes = unsafe { std::slice::from_raw_parts(data, len) };
        let model = nape_format::read(bytes)
            .map_err(|e| format_failure(e, &format!("model bytes ({len} bytes)")))?;
        // SAFETY: as above.
        unsafe { out.write(Box::into_raw(new_model(model))) };
        Ok(())
    })
}

/// Frees a model. NULL is ignored. Worlds made from it stay valid (they own their data).
///
/// # Safety
/// `model` is NULL or a pointer from a `nape_model_load_*` call, not freed before and not
/// used after this call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_model_free(model: *mut NapeModel) {
    if !model.is_null() {
        // SAFETY: the pointer came from Box::into_raw and is freed once (contract).
        let b = unsafe { Box::from_raw(model) };
        // Dropping plain data cannot panic in practice; keep the boundary closed anyway.
        let _ = catch_unwind(AssertUnwindSafe(move || drop(b)));
    }
}

/// Writes the model's sizes into `*out`.
///
/// # Safety
/// `model` is NULL or a live model; `out` is NULL or valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_model_counts(
    model: *const NapeModel,
    out: *mut NapeCounts,
) -> NapeStatus {
    guard(|| {
        // SAFETY: NULL or a live model (contract).
        let m = unsafe { model.as_ref() }.ok_or_else(|| null("model"))?;
        // SAFETY: NULL or valid for one write (contract).
        unsafe { write_out(out, "out", m.counts) }
    })
}

/// Sets `*out` to the name of item `item` of `group` (a NUL-terminated UTF-8 string owned
/// by the model, valid until [`nape_model_free`]).
///
/// # Safety
/// `model` is NULL or a live model; `out` is NULL or valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_model_name(
    model: *const NapeModel,
    group: NapeGroup,
    item: usize,
    out: *mut *const c_char,
) -> NapeStatus {
    guard(|| {
        // SAFETY: NULL or a live model (contract).
        let m = unsafe { model.as_ref() }.ok_or_else(|| null("model"))?;
        let (names, what) = match group {
            NapeGroup::Body => (&m.names[0], "body"),
            NapeGroup::Joint => (&m.names[1], "joint"),
            NapeGroup::Actuator => (&m.names[2], "actuator"),
            NapeGroup::FeBody => (&m.names[3], "FE body"),
        };
        let i = index(item, names.len(), what)?;
        // SAFETY: NULL or valid for one write (contract).
        unsafe { write_out(out, "out", names[i].as_ptr()) }
    })
}

// ---------------------------------------------------------------------------- worlds

/// Fills `*out` with the runtime's default options.
///
/// # Safety
/// `out` is NULL or valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_options_default(out: *mut NapeOptions) -> NapeStatus {
    guard(|| {
        let d = Options::default();
        let o = NapeOptions {
            integrator: match d.integrator {
                Integrator::Trapezoidal => NapeIntegrator::Trapezoidal,
                Integrator::BackwardEuler => NapeIntegrator::BackwardEuler,
                Integrator::Bdf2 => NapeIntegrator::Bdf2,
            },
            newton_iterations: d.newton_iterations,
            threads: d.threads,
            fail_on_inversion: d.fail_on_inversion,
            max_speed: d.max_speed,
            reduced_modes: d.reduced_modes,
            reduced_min_nodes: d.reduced_min_nodes,
        };
        // SAFETY: NULL or valid for one write (contract).
        unsafe { write_out(out, "out", o) }
    })
}

/// Builds a world at time 0 in the rest pose from `model` into `*out`, with `options`
/// (NULL: the defaults). The world owns its data: `model` may be freed afterwards.
///
/// On failure `*out` is set to NULL: `NAPE_STATUS_MODEL` (the runtime refuses the model),
/// `NAPE_STATUS_INVALID_ARGUMENT` (bad options).
///
/// # Safety
/// `model` is NULL or a live model; `options` is NULL or valid for one read; `out` is NULL
/// or valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_new(
    model: *const NapeModel,
    options: *const NapeOptions,
    out: *mut *mut NapeWorld,
) -> NapeStatus {
    guard(|| {
        // SAFETY: NULL or valid for one write (contract).
        unsafe { write_out(out, "out", std::ptr::null_mut())? };
        // SAFETY: NULL or a live model (contract).
        let m = unsafe { model.as_ref() }.ok_or_else(|| null("model"))?;
        let mut opts = Options::default();
        // SAFETY: NULL or valid for one read (contract).
        if let Some(o) = unsafe { options.as_ref() } {
            if o.threads == 0 || o.max_speed.is_nan() || o.max_speed <= 0.0 {
                return Err(Failure::new(
                    NapeStatus::InvalidArgument,
                    format!(
                        "options: threads {} (at least 1), max_speed {} (positive)",
                        o.threads, o.max_speed
                    ),
                ));
            }
            opts.integrator = match o.integrator {
                NapeIntegrator::BackwardEuler => Integrator::BackwardEuler,
                NapeIntegrator::Trapezoidal => Integrator::Trapezoidal,
                NapeIntegrator::Bdf2 => Integrator::Bdf2,
            };
            opts.newton_iterations = o.newton_iterations;
            opts.threads = o.threads;
            opts.fail_on_inversion = o.fail_on_inversion;
            opts.max_speed = o.max_speed;
            opts.reduced_modes = o.reduced_modes;
            opts.reduced_min_nodes = o.reduced_min_nodes;
        }
        let world = World::new(&m.model, opts)?;
        let w = Box::new(NapeWorld {
            world,
            counts: m.counts,
            skin: Vec::new(),
            poisoned: false,
        });
        // SAFETY: as above.
        unsafe { out.write(Box::into_raw(w)) };
        Ok(())
    })
}

/// Frees a world. NULL is ignored. Pointers borrowed from it become invalid.
///
/// # Safety
/// `world` is NULL or a pointer from [`nape_world_new`], not freed before, not in use by
/// another thread and not used after this call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_free(world: *mut NapeWorld) {
    if !world.is_null() {
        // SAFETY: the pointer came from Box::into_raw and is freed once (contract).
        let b = unsafe { Box::from_raw(world) };
        let _ = catch_unwind(AssertUnwindSafe(move || drop(b)));
    }
}

/// Writes the world's sizes (those of its model) into `*out`.
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now; `out` is NULL or valid
/// for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_counts(
    world: *mut NapeWorld,
    out: *mut NapeCounts,
) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe { with_world(world, |w| write_out(out, "out", w.counts)) }
}

/// Prescribes the values of joint `joint` (`values[3]`, rad; a revolute joint uses
/// `values[0]`), overriding the scene's track until [`nape_world_clear_joint_values`].
/// Only joints with a kinematic child are driven; values are clamped to the joint limits.
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now; `values` is NULL or valid
/// for 3 reads.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_set_joint_values(
    world: *mut NapeWorld,
    joint: usize,
    values: *const f64,
) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with_world(world, |w| {
            if values.is_null() {
                return Err(null("values"));
            }
            index(joint, w.counts.joints, "joint")?;
            // SAFETY: non-NULL and valid for 3 reads (contract).
            let v = std::slice::from_raw_parts(values, 3);
            w.world.set_joint_values(joint, [v[0], v[1], v[2]])?;
            Ok(())
        })
    }
}

/// Returns joint `joint` to its scene track (or to zero without one).
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_clear_joint_values(
    world: *mut NapeWorld,
    joint: usize,
) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with_world(world, |w| {
            index(joint, w.counts.joints, "joint")?;
            w.world.clear_joint_values(joint)?;
            Ok(())
        })
    }
}

/// Applies a constant external force `force[3]` (N, world frame) to particle `particle`
/// (FE nodes first, then simulated skin vertices) at every step until it is replaced or
/// [`nape_world_clear_external_forces`] is called.
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now; `force` is NULL or valid
/// for 3 reads.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_set_particle_force(
    world: *mut NapeWorld,
    particle: usize,
    force: *const f64,
) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with_world(world, |w| {
            if force.is_null() {
                return Err(null("force"));
            }
            // SAFETY: non-NULL and valid for 3 reads (contract).
            let f = std::slice::from_raw_parts(force, 3);
            w.world.set_particle_force(particle, [f[0], f[1], f[2]])?;
            Ok(())
        })
    }
}

/// Removes every external force set by [`nape_world_set_particle_force`].
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_clear_external_forces(world: *mut NapeWorld) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with_world(world, |w| {
            w.world.clear_external_forces();
            Ok(())
        })
    }
}

/// Writes joint `joint`'s current angles (X-Y′-Z″ Euler angles; revolute: the angle, then
/// two zeros), rad, into `out[3]`.
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now; `out` is NULL or valid
/// for 3 writes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_joint_angles(
    world: *mut NapeWorld,
    joint: usize,
    out: *mut f64,
) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with_world(world, |w| {
            index(joint, w.counts.joints, "joint")?;
            copy_out(
                w.world.joint_angles(joint).into_iter(),
                out,
                3,
                std::ptr::null_mut(),
            )
        })
    }
}

/// Sets the activation (0 to 1) of actuator `actuator`, overriding the scene's track.
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_set_activation(
    world: *mut NapeWorld,
    actuator: usize,
    activation: f64,
) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with_world(world, |w| {
            index(actuator, w.counts.actuators, "actuator")?;
            w.world.set_activation(actuator, activation)?;
            Ok(())
        })
    }
}

/// Copies the current activations (one per actuator) into `out` (see "Buffers" in
/// docs/embedding.md: `required` gets the count; `out` NULL with `capacity` 0 only asks).
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now; `out` is NULL or valid for
/// `capacity` writes; `required` is NULL or valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_activations(
    world: *mut NapeWorld,
    out: *mut f64,
    capacity: usize,
    required: *mut usize,
) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with_world(world, |w| {
            copy_out(
                w.world.activations().iter().copied(),
                out,
                capacity,
                required,
            )
        })
    }
}

/// Advances the world by `dt` seconds; fills `*report` when it is not NULL.
///
/// A failed step (`NAPE_STATUS_STEP_FAILED`) leaves the world at the state before it.
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now; `report` is NULL or valid
/// for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_step(
    world: *mut NapeWorld,
    dt: f64,
    report: *mut NapeStepReport,
) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with_world(world, |w| {
            let start = Instant::now();
            let r = w.world.step(dt)?;
            let step_seconds = start.elapsed().as_secs_f64();
            if !report.is_null() {
                // SAFETY: non-NULL and valid for one write (contract).
                report.write(NapeStepReport {
                    time: r.time,
                    solves: r.solves,
                    factorizations: r.factorizations,
                    active_limits: r.active_limits,
                    inverted_elements: r.inverted_elements,
                    energy: NapeEnergy {
                        kinetic: r.energy.kinetic,
                        potential: r.energy.potential,
                    },
                    assemble_seconds: r.assemble_seconds,
                    factor_seconds: r.factor_seconds,
                    solve_seconds: r.solve_seconds,
                    step_seconds,
                });
            }
            Ok(())
        })
    }
}

/// Writes the simulated time, s, into `*out`.
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now; `out` is NULL or valid
/// for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_time(world: *mut NapeWorld, out: *mut f64) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe { with_world(world, |w| write_out(out, "out", w.world.time())) }
}

/// Writes the energy at the last evaluation into `*out`.
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now; `out` is NULL or valid
/// for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_energy(
    world: *mut NapeWorld,
    out: *mut NapeEnergy,
) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with_world(world, |w| {
            let e = w.world.energy();
            write_out(
                out,
                "out",
                NapeEnergy {
                    kinetic: e.kinetic,
                    potential: e.potential,
                },
            )
        })
    }
}

/// Copies every skin vertex position (3 values per vertex, `x y z`, m, model order) into
/// `out`; `required` gets `3 * skin_vertices`.
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now; `out` is NULL or valid for
/// `capacity` writes; `required` is NULL or valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_skin_positions(
    world: *mut NapeWorld,
    out: *mut f64,
    capacity: usize,
    required: *mut usize,
) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with_world(world, |w| {
            if out.is_null() && capacity == 0 {
                // A size query: no need to compute the positions.
                return copy_out(
                    std::iter::repeat_n(0.0, 3 * w.counts.skin_vertices),
                    out,
                    0,
                    required,
                );
            }
            w.world.skin_positions(&mut w.skin);
            copy_out(
                w.skin.as_flattened().iter().copied(),
                out,
                capacity,
                required,
            )
        })
    }
}

/// Copies the node positions of FE body `fe_body` (3 values per node, m) into `out`;
/// `required` gets `3 * nodes`.
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now; `out` is NULL or valid for
/// `capacity` writes; `required` is NULL or valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_fe_nodes(
    world: *mut NapeWorld,
    fe_body: usize,
    out: *mut f64,
    capacity: usize,
    required: *mut usize,
) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with_world(world, |w| {
            index(fe_body, w.counts.fe_bodies, "FE body")?;
            copy_out(
                flat(w.world.fe_nodes(fe_body)).iter().copied(),
                out,
                capacity,
                required,
            )
        })
    }
}

/// Borrows the node positions of FE body `fe_body`: `*out` points at `*len` doubles
/// (3 per node, `x y z`, m) inside the world. The pointer stays valid, and its values
/// current, until the next call that changes the world (step, set, free); read it, do not
/// write through it.
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now; `out` and `len` are NULL
/// or valid for one write each.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_fe_nodes_borrow(
    world: *mut NapeWorld,
    fe_body: usize,
    out: *mut *const f64,
    len: *mut usize,
) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with_world(world, |w| {
            if out.is_null() || len.is_null() {
                return Err(null("out or len"));
            }
            index(fe_body, w.counts.fe_bodies, "FE body")?;
            let nodes = flat(w.world.fe_nodes(fe_body));
            out.write(nodes.as_ptr());
            len.write(nodes.len());
            Ok(())
        })
    }
}

/// Copies every body's frame pose in the world (7 values per body: translation `x y z`,
/// m, then the unit quaternion `w x y z`) into `out`; `required` gets `7 * bodies`.
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now; `out` is NULL or valid for
/// `capacity` writes; `required` is NULL or valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_world_body_poses(
    world: *mut NapeWorld,
    out: *mut f64,
    capacity: usize,
    required: *mut usize,
) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with_world(world, |w| {
            let world = &w.world;
            let poses = (0..w.counts.bodies).flat_map(|b| {
                let p = world.body_pose(b);
                let (t, q) = (p.translation, p.rotation);
                [t[0], t[1], t[2], q[0], q[1], q[2], q[3]]
            });
            copy_out(
                poses.collect::<Vec<_>>().into_iter(),
                out,
                capacity,
                required,
            )
        })
    }
}

/// Writes the state digest (docs/embedding.md: FNV-1a 64 over skin vertices, FE nodes and
/// body poses) into `*out`.
///
/// # Safety
/// `world` is NULL or a live world used by no other thread now; `out` is NULL or valid
/// for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nape_state_digest(world: *mut NapeWorld, out: *mut u64) -> NapeStatus {
    // SAFETY: forwarded contract.
    unsafe {
        with_world(world, |w| {
            write_out(out, "out", state_digest(&w.world, &w.counts))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn last_error() -> String {
        // SAFETY: nape_last_error returns a live NUL-terminated string on this thread.
        unsafe { CStr::from_ptr(nape_last_error()) }
            .to_string_lossy()
            .into_owned()
    }

    #[test]
    fn a_panic_becomes_a_status_with_its_message() {
        assert_eq!(guard(|| panic!("boom at the boundary")), NapeStatus::Panic);
        let msg = last_error();
        assert!(
            msg.contains("panic") && msg.contains("boom at the boundary"),
            "{msg}"
        );
    }

    #[test]
    fn a_world_that_panicked_is_poisoned() {
        let model = nape_format::sample::sample_model();
        let world = Box::into_raw(Box::new(NapeWorld {
            world: World::new(&model, Options::default()).expect("world"),
            counts: NapeCounts::of(&model),
            skin: Vec::new(),
            poisoned: false,
        }));
        // SAFETY: `world` is a live world from Box::into_raw, freed once at the end.
        unsafe {
            assert_eq!(with_world(world, |_| panic!("half-way")), NapeStatus::Panic);
            assert_eq!(
                nape_world_step(world, 1.0 / 60.0, std::ptr::null_mut()),
                NapeStatus::Poisoned
            );
            assert!(
                last_error().contains("can only be freed"),
                "{}",
                last_error()
            );
            nape_world_free(world);
        }
    }
}
