//! The C ABI called from Rust the way a C program calls it: statuses, messages, buffers,
//! borrowed pointers and the digest, on the format's sample model.

// These tests call the `extern "C"` functions with raw pointers, as a C caller does.
#![allow(unsafe_code, clippy::expect_used, clippy::unwrap_used)]

use std::ffi::{CStr, CString};
use std::ptr::{null, null_mut};

use nape_capi::*;

fn last_error() -> String {
    unsafe { CStr::from_ptr(nape_last_error()) }
        .to_string_lossy()
        .into_owned()
}

fn sample_bytes() -> Vec<u8> {
    nape_format::write(&nape_format::sample::sample_model()).expect("sample model encodes")
}

/// A model and a world of the sample model, freed on drop.
struct Sample {
    model: *mut NapeModel,
    world: *mut NapeWorld,
}

impl Sample {
    fn new() -> Sample {
        let bytes = sample_bytes();
        let mut model = null_mut();
        let s = unsafe { nape_model_load_bytes(bytes.as_ptr(), bytes.len(), &mut model) };
        assert_eq!(s, NapeStatus::Ok, "{}", last_error());
        let mut world = null_mut();
        let s = unsafe { nape_world_new(model, null(), &mut world) };
        assert_eq!(s, NapeStatus::Ok, "{}", last_error());
        Sample { model, world }
    }

    fn counts(&self) -> NapeCounts {
        let mut c = NapeCounts::default();
        assert_eq!(
            unsafe { nape_model_counts(self.model, &mut c) },
            NapeStatus::Ok
        );
        c
    }
}

impl Drop for Sample {
    fn drop(&mut self) {
        unsafe {
            nape_world_free(self.world);
            nape_model_free(self.model);
        }
    }
}

#[test]
fn a_missing_file_is_an_io_error_naming_the_file() {
    let path = CString::new("/nonexistent/dir/neck.nape").unwrap();
    // A non-NULL value that the failure must reset to NULL.
    let mut model: *mut NapeModel = std::ptr::NonNull::dangling().as_ptr();
    let s = unsafe { nape_model_load_file(path.as_ptr(), &mut model) };
    assert_eq!(s, NapeStatus::Io);
    assert!(model.is_null());
    let msg = last_error();
    assert!(msg.contains("/nonexistent/dir/neck.nape"), "{msg}");
}

#[test]
fn a_file_that_is_not_a_model_is_a_format_error_naming_the_file_and_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("garbage.nape");
    std::fs::write(&file, b"not a model").unwrap();
    let path = CString::new(file.to_str().unwrap()).unwrap();
    let mut model = null_mut();
    let s = unsafe { nape_model_load_file(path.as_ptr(), &mut model) };
    assert_eq!(s, NapeStatus::Format);
    let msg = last_error();
    assert!(
        msg.contains("garbage.nape") && msg.contains("header length"),
        "{msg}"
    );

    let mut bytes = sample_bytes();
    let last = bytes.len() - 1;
    bytes[last] ^= 0xff; // the content digest no longer matches
    let s = unsafe { nape_model_load_bytes(bytes.as_ptr(), bytes.len(), &mut model) };
    assert_eq!(s, NapeStatus::Format);
    assert!(last_error().contains("digest"), "{}", last_error());
}

#[test]
fn null_pointers_are_refused_with_a_message() {
    let mut model = null_mut();
    assert_eq!(
        unsafe { nape_model_load_file(null(), &mut model) },
        NapeStatus::NullPointer
    );
    assert!(last_error().contains("path"), "{}", last_error());
    assert_eq!(
        unsafe { nape_model_load_bytes(null(), 0, &mut model) },
        NapeStatus::NullPointer
    );
    assert_eq!(
        unsafe { nape_world_step(null_mut(), 0.01, null_mut()) },
        NapeStatus::NullPointer
    );
    assert!(last_error().contains("world"), "{}", last_error());
    let sample = Sample::new();
    assert_eq!(
        unsafe { nape_world_new(sample.model, null(), null_mut()) },
        NapeStatus::NullPointer
    );
    assert_eq!(
        unsafe { nape_world_skin_positions(sample.world, null_mut(), 3, null_mut()) },
        NapeStatus::NullPointer
    );
    // Freeing NULL is a no-op.
    unsafe {
        nape_model_free(null_mut());
        nape_world_free(null_mut());
    }
}

#[test]
fn buffers_are_sized_by_a_query_and_a_short_buffer_is_refused() {
    let sample = Sample::new();
    let counts = sample.counts();
    assert!(counts.skin_vertices > 0 && counts.bodies > 0 && counts.fe_bodies > 0);
    let mut required = 0;
    let s = unsafe { nape_world_skin_positions(sample.world, null_mut(), 0, &mut required) };
    assert_eq!(s, NapeStatus::Ok);
    assert_eq!(required, 3 * counts.skin_vertices);

    let mut short = vec![0.0; required - 1];
    let s = unsafe {
        nape_world_skin_positions(sample.world, short.as_mut_ptr(), short.len(), &mut required)
    };
    assert_eq!(s, NapeStatus::BufferTooSmall);
    assert_eq!(required, 3 * counts.skin_vertices);
    assert!(
        short.iter().all(|&v| v == 0.0),
        "nothing is written on failure"
    );

    // The skin at rest is the model's skin (carried vertices go through their carrier's
    // pose, so up to rounding).
    let mut skin = vec![f64::NAN; required];
    let s = unsafe {
        nape_world_skin_positions(sample.world, skin.as_mut_ptr(), skin.len(), null_mut())
    };
    assert_eq!(s, NapeStatus::Ok);
    let model = nape_format::sample::sample_model();
    let rest = model.skin.vertices.as_flattened();
    assert!(
        skin.iter().zip(rest).all(|(a, b)| (a - b).abs() < 1e-12),
        "{skin:?}"
    );

    let mut poses = vec![0.0; 7 * counts.bodies];
    let s = unsafe {
        nape_world_body_poses(sample.world, poses.as_mut_ptr(), poses.len(), &mut required)
    };
    assert_eq!(s, NapeStatus::Ok);
    assert_eq!(required, poses.len());
    for (b, body) in model.bodies.iter().enumerate() {
        let p = &poses[7 * b..7 * b + 7];
        for k in 0..3 {
            assert!(
                (p[k] - body.rest_pose.translation[k]).abs() < 1e-12,
                "{p:?}"
            );
        }
        let norm: f64 = p[3..].iter().map(|q| q * q).sum();
        assert!((norm - 1.0).abs() < 1e-12);
    }
}

#[test]
fn borrowed_fe_nodes_equal_the_copied_ones_and_follow_the_steps() {
    let sample = Sample::new();
    let (mut ptr, mut len) = (null(), 0);
    let s = unsafe { nape_world_fe_nodes_borrow(sample.world, 0, &mut ptr, &mut len) };
    assert_eq!(s, NapeStatus::Ok);
    let before = unsafe { std::slice::from_raw_parts(ptr, len) }.to_vec();
    let model = nape_format::sample::sample_model();
    assert_eq!(before, model.fe_bodies[0].nodes.as_flattened());
    for _ in 0..5 {
        let mut report = NapeStepReport::default();
        assert_eq!(
            unsafe { nape_world_step(sample.world, 1.0 / 60.0, &mut report) },
            NapeStatus::Ok,
            "{}",
            last_error()
        );
        assert!(report.solves >= 1);
    }
    let s = unsafe { nape_world_fe_nodes_borrow(sample.world, 0, &mut ptr, &mut len) };
    assert_eq!(s, NapeStatus::Ok);
    let borrowed = unsafe { std::slice::from_raw_parts(ptr, len) }.to_vec();
    let mut copied = vec![0.0; len];
    let s = unsafe { nape_world_fe_nodes(sample.world, 0, copied.as_mut_ptr(), len, null_mut()) };
    assert_eq!(s, NapeStatus::Ok);
    assert_eq!(borrowed, copied);
    assert_ne!(borrowed, before, "the FE body moved over 5 steps");
    let mut time = 0.0;
    assert_eq!(
        unsafe { nape_world_time(sample.world, &mut time) },
        NapeStatus::Ok
    );
    assert!((time - 5.0 / 60.0).abs() < 1e-12);
}

#[test]
fn bad_inputs_are_invalid_arguments_with_the_runtime_message() {
    let sample = Sample::new();
    let counts = sample.counts();
    let s = unsafe { nape_world_step(sample.world, 0.0, null_mut()) };
    assert_eq!(s, NapeStatus::InvalidArgument);
    assert!(last_error().contains("time step"), "{}", last_error());
    let s = unsafe { nape_world_set_activation(sample.world, counts.actuators, 0.5) };
    assert_eq!(s, NapeStatus::InvalidArgument);
    assert!(last_error().contains("actuator"), "{}", last_error());
    let s = unsafe { nape_world_set_activation(sample.world, 0, 1.5) };
    assert_eq!(s, NapeStatus::InvalidArgument);
    assert!(last_error().contains("range [0, 1]"), "{}", last_error());
    let values = [f64::NAN, 0.0, 0.0];
    let s = unsafe { nape_world_set_joint_values(sample.world, 0, values.as_ptr()) };
    assert_eq!(s, NapeStatus::InvalidArgument);
    let s = unsafe { nape_world_set_particle_force(sample.world, 0, values.as_ptr()) };
    assert_eq!(s, NapeStatus::InvalidArgument);
    assert!(last_error().contains("not finite"), "{}", last_error());
    let s = unsafe { nape_world_set_particle_force(sample.world, 0, null()) };
    assert_eq!(s, NapeStatus::NullPointer);
    let s = unsafe { nape_world_set_particle_force(sample.world, usize::MAX, [0.0; 3].as_ptr()) };
    assert_eq!(s, NapeStatus::InvalidArgument);
    assert!(last_error().contains("particle"), "{}", last_error());
    let s =
        unsafe { nape_world_fe_nodes(sample.world, counts.fe_bodies, null_mut(), 0, null_mut()) };
    assert_eq!(s, NapeStatus::InvalidArgument);
    assert!(last_error().contains("FE body"), "{}", last_error());
    let mut name = null();
    let s = unsafe { nape_model_name(sample.model, NapeGroup::Joint, counts.joints, &mut name) };
    assert_eq!(s, NapeStatus::InvalidArgument);
}

#[test]
fn inputs_reach_the_world() {
    let sample = Sample::new();
    let s = unsafe { nape_world_set_activation(sample.world, 0, 0.25) };
    assert_eq!(s, NapeStatus::Ok, "{}", last_error());
    let mut act = vec![0.0; sample.counts().actuators];
    let s =
        unsafe { nape_world_activations(sample.world, act.as_mut_ptr(), act.len(), null_mut()) };
    assert_eq!(s, NapeStatus::Ok);
    assert_eq!(act[0], 0.25);

    // The first joint with a kinematic child follows the prescribed values.
    let model = nape_format::sample::sample_model();
    let joint = model
        .joints
        .iter()
        .position(|j| model.bodies[j.child as usize].motion == nape_format::Motion::Kinematic)
        .expect("the sample has a driven joint");
    let values = [0.05, 0.0, 0.0];
    let s = unsafe { nape_world_set_joint_values(sample.world, joint, values.as_ptr()) };
    assert_eq!(s, NapeStatus::Ok, "{}", last_error());
    assert_eq!(
        unsafe { nape_world_step(sample.world, 1.0 / 60.0, null_mut()) },
        NapeStatus::Ok,
        "{}",
        last_error()
    );
    let mut angles = [0.0; 3];
    let s = unsafe { nape_world_joint_angles(sample.world, joint, angles.as_mut_ptr()) };
    assert_eq!(s, NapeStatus::Ok);
    assert!((angles[0] - 0.05).abs() < 1e-9, "{angles:?}");
    let mut energy = NapeEnergy::default();
    assert_eq!(
        unsafe { nape_world_energy(sample.world, &mut energy) },
        NapeStatus::Ok
    );
    assert!(energy.kinetic.is_finite() && energy.potential.is_finite());

    let mut name = null();
    let s = unsafe { nape_model_name(sample.model, NapeGroup::Joint, joint, &mut name) };
    assert_eq!(s, NapeStatus::Ok);
    let name = unsafe { CStr::from_ptr(name) }.to_str().unwrap();
    assert_eq!(name, model.joints[joint].name);
}

#[test]
fn the_abi_digest_is_the_rust_digest_of_the_same_steps() {
    let sample = Sample::new();
    let model = nape_format::sample::sample_model();
    let mut world = nape_runtime::World::new(&model, nape_runtime::Options::default()).unwrap();
    for _ in 0..10 {
        world.step(1.0 / 60.0).unwrap();
        assert_eq!(
            unsafe { nape_world_step(sample.world, 1.0 / 60.0, null_mut()) },
            NapeStatus::Ok
        );
    }
    let mut abi = 0;
    assert_eq!(
        unsafe { nape_state_digest(sample.world, &mut abi) },
        NapeStatus::Ok
    );
    assert_eq!(abi, state_digest(&world, &NapeCounts::of(&model)));
    world.step(1.0 / 60.0).unwrap();
    assert_ne!(abi, state_digest(&world, &NapeCounts::of(&model)));
}

#[test]
fn the_last_error_is_per_thread_and_survives_successful_calls() {
    let mut model = null_mut();
    let _ = unsafe { nape_model_load_bytes(null(), 0, &mut model) };
    let here = last_error();
    assert!(here.contains("data is NULL"), "{here}");
    std::thread::spawn(|| {
        assert_eq!(last_error(), "", "a new thread starts with no message");
        let _ = unsafe { nape_world_step(null_mut(), 1.0, null_mut()) };
        assert!(last_error().contains("world is NULL"));
    })
    .join()
    .unwrap();
    let mut options = NapeOptions {
        integrator: NapeIntegrator::Trapezoidal,
        newton_iterations: 9,
        threads: 9,
        fail_on_inversion: true,
        max_speed: 1.0,
        reduced_modes: 9,
        reduced_min_nodes: 9,
    };
    assert_eq!(
        unsafe { nape_options_default(&mut options) },
        NapeStatus::Ok
    );
    assert_eq!(options.integrator, NapeIntegrator::BackwardEuler);
    assert_eq!(options.threads, 1);
    assert_eq!(options.reduced_modes, 0);
    assert_eq!(options.reduced_min_nodes, 0);
    assert_eq!(
        last_error(),
        here,
        "other threads and successes leave it alone"
    );
    let name = unsafe { CStr::from_ptr(nape_status_name(NapeStatus::StepFailed)) };
    assert_eq!(name.to_str().unwrap(), "NAPE_STATUS_STEP_FAILED");
}

#[test]
fn bad_options_are_refused() {
    let bytes = sample_bytes();
    let mut model = null_mut();
    assert_eq!(
        unsafe { nape_model_load_bytes(bytes.as_ptr(), bytes.len(), &mut model) },
        NapeStatus::Ok
    );
    let mut options = NapeOptions {
        integrator: NapeIntegrator::BackwardEuler,
        newton_iterations: 0,
        threads: 0,
        fail_on_inversion: false,
        max_speed: 100.0,
        reduced_modes: 0,
        reduced_min_nodes: 0,
    };
    let mut world = null_mut();
    let s = unsafe { nape_world_new(model, &options, &mut world) };
    assert_eq!(s, NapeStatus::InvalidArgument);
    assert!(world.is_null());
    options.threads = 1;
    let s = unsafe { nape_world_new(model, &options, &mut world) };
    assert_eq!(s, NapeStatus::Ok);
    // Reduced FE pieces step the same model, to another state.
    options.reduced_modes = 4;
    let mut reduced = null_mut();
    let s = unsafe { nape_world_new(model, &options, &mut reduced) };
    assert_eq!(s, NapeStatus::Ok, "{}", last_error());
    let (mut full_digest, mut reduced_digest) = (0u64, 0u64);
    for _ in 0..10 {
        assert_eq!(
            unsafe { nape_world_step(world, 1.0 / 60.0, null_mut()) },
            NapeStatus::Ok
        );
        assert_eq!(
            unsafe { nape_world_step(reduced, 1.0 / 60.0, null_mut()) },
            NapeStatus::Ok
        );
    }
    assert_eq!(
        unsafe { nape_state_digest(world, &mut full_digest) },
        NapeStatus::Ok
    );
    assert_eq!(
        unsafe { nape_state_digest(reduced, &mut reduced_digest) },
        NapeStatus::Ok
    );
    assert_ne!(full_digest, reduced_digest);
    unsafe {
        nape_world_free(world);
        nape_world_free(reduced);
        nape_model_free(model);
    }
}
