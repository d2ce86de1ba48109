//! The export on a real trajectory of nape-format's sample model (simulated here by nape-sim):
//! the glTF layout of docs/export.md, morph targets and bone channels against the MCAP file
//! read independently with the `mcap` crate, accessor bounds, the USD exchange, and refused
//! inputs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nape_format::Model;

use super::*;
use crate::motion::select_frames;

struct Run {
    _dir: tempfile::TempDir,
    model: PathBuf,
    trajectory: PathBuf,
}

/// nape-sim on the sample model for `duration` s at 60 Hz.
fn simulate(model: &Model, duration: f64, lbs: bool) -> Run {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("sample.nape");
    nape_format::write_file(model, &path).expect("write model");
    let out = dir.path().join("sim");
    let summary = nape_sim::run(&nape_sim::SimOptions {
        model: path.clone(),
        scene: None,
        out: out.clone(),
        dt: 1.0 / 60.0,
        integrator: nape_runtime::Integrator::BackwardEuler,
        vtu_every: 1000,
        mcap_every: 1,
        duration: Some(duration),
        lbs,
        threads: 1,
        progress: false,
        max_inverted: 0,
        reduced_modes: 0,
        reduced_min_nodes: 0,
    })
    .expect("simulate");
    assert!(summary.failures.is_empty(), "{:?}", summary.failures);
    Run {
        _dir: dir,
        model: path,
        trajectory: out.join("trajectory.mcap"),
    }
}

fn all_layers() -> Vec<Layer> {
    Layer::parse_list("skin,bones,muscles,springs").expect("layers")
}

fn motion(run: &Run, fps: Option<f64>, layers: &[Layer]) -> Motion {
    let model = nape_format::read_file(&run.model).expect("model");
    let t = Trajectory::read(&run.trajectory, &model).expect("trajectory");
    Motion::build(&model, &t, fps, layers).expect("motion")
}

/// The raw channel `topic` of an MCAP file by log time (ns), decoded here, not by the exporter.
fn mcap_rows(path: &Path, topic: &str) -> BTreeMap<u64, Vec<[f64; 3]>> {
    let bytes = std::fs::read(path).expect("mcap");
    let mut out = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        if m.channel.topic == topic {
            let v: Vec<f64> = m
                .data
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect();
            out.insert(
                m.log_time,
                v.chunks_exact(3).map(|r| [r[0], r[1], r[2]]).collect(),
            );
        }
    }
    out
}

/// Body name -> (translation, rotation xyzw).
type Poses = BTreeMap<String, ([f64; 3], [f64; 4])>;

/// The `/tf` poses by log time.
fn mcap_poses(path: &Path) -> BTreeMap<u64, Poses> {
    let bytes = std::fs::read(path).expect("mcap");
    let mut out = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        if m.channel.topic == "/tf" {
            let v: serde_json::Value = serde_json::from_slice(&m.data).expect("json");
            let mut poses = BTreeMap::new();
            for t in v["transforms"].as_array().expect("transforms") {
                let f = |o: &serde_json::Value, k: &str| o[k].as_f64().expect("number");
                let (tr, r) = (&t["translation"], &t["rotation"]);
                poses.insert(
                    t["child_frame_id"].as_str().expect("name").to_string(),
                    (
                        [f(tr, "x"), f(tr, "y"), f(tr, "z")],
                        [f(r, "x"), f(r, "y"), f(r, "z"), f(r, "w")],
                    ),
                );
            }
            out.insert(m.log_time, poses);
        }
    }
    out
}

/// The recorded entry nearest to `t` seconds.
fn nearest<T>(map: &BTreeMap<u64, T>, t: f64) -> &T {
    let ns = (t * 1e9).round() as i128;
    map.iter()
        .min_by_key(|(k, _)| (**k as i128 - ns).abs())
        .map(|(_, v)| v)
        .expect("frames")
}

fn glb(m: &Motion) -> (::gltf::Document, Vec<u8>) {
    let (bytes, _) = gltf::write_glb(m).expect("glb");
    let g = ::gltf::Gltf::from_slice(&bytes).expect("a valid glTF");
    let blob = g.blob.clone().expect("BIN chunk");
    (g.document, blob)
}

fn node<'a>(doc: &'a ::gltf::Document, name: &str) -> ::gltf::Node<'a> {
    doc.nodes()
        .find(|n| n.name() == Some(name))
        .unwrap_or_else(|| panic!("no node {name}"))
}

#[test]
fn frames_are_the_recorded_ones_nearest_to_k_over_fps() {
    let times: Vec<f64> = (0..=10).map(|i| i as f64 / 60.0).collect();
    assert_eq!(select_frames(&times, 30.0), [0, 2, 4, 6, 8, 10]);
    assert_eq!(select_frames(&times, 60.0), (0..=10).collect::<Vec<_>>());
    // 24 fps from 60: k/24 s lies 2.5 recorded frames apart; ties go to the earlier frame
    assert_eq!(select_frames(&times, 24.0), [0, 2, 5, 7, 10]);
    // a last frame off the grid (a failed run) is not a frame of its own
    let mut off = times.clone();
    off.push(10.4 / 60.0);
    assert_eq!(select_frames(&off, 30.0), [0, 2, 4, 6, 8, 10]);
    assert!(select_frames(&[], 30.0).is_empty());
}

#[test]
fn the_glb_has_the_contract_layout() {
    let model = nape_format::sample::sample_model();
    let run = simulate(&model, 0.5, true);
    let m = motion(&run, None, &all_layers());
    assert_eq!(m.fps, 30.0, "60 Hz recordings export at 30 fps by default");
    let frames = 16; // 0 ..= 0.5 s at 30 fps
    assert_eq!(m.times.len(), frames);
    let (doc, _) = glb(&m);
    let scene = doc.default_scene().expect("default scene");
    assert_eq!(scene.name(), Some("flexion"));
    let top: Vec<&str> = scene.nodes().filter_map(|n| n.name()).collect();
    assert_eq!(top, ["bones", "muscles", "skin", "skin_lbs", "springs"]);
    let bones: Vec<String> = node(&doc, "bones")
        .children()
        .filter_map(|n| n.name().map(String::from))
        .collect();
    let names: Vec<String> = model.bodies.iter().map(|b| b.name.clone()).collect();
    assert_eq!(bones, names);
    let muscles: Vec<String> = node(&doc, "muscles")
        .children()
        .filter_map(|n| n.name().map(String::from))
        .collect();
    let fe: Vec<String> = model.fe_bodies.iter().map(|f| f.name.clone()).collect();
    assert_eq!(muscles, fe);
    for name in [
        "skin",
        "skin_lbs",
        "springs",
        model.fe_bodies[0].name.as_str(),
    ] {
        let mesh = node(&doc, name).mesh().expect("a mesh");
        for p in mesh.primitives() {
            assert_eq!(p.morph_targets().count(), frames, "{name}");
        }
        let mode = mesh.primitives().next().expect("primitive").mode();
        let lines = name == "springs";
        assert_eq!(mode == ::gltf::mesh::Mode::Lines, lines, "{name}");
    }
    for b in node(&doc, "bones").children() {
        assert!(b.mesh().is_some(), "every sample body has a surface");
    }
    let anims: Vec<_> = doc.animations().collect();
    assert_eq!(anims.len(), 1);
    assert_eq!(anims[0].name(), Some("flexion"));
    let targets: Vec<(String, ::gltf::animation::Property)> = anims[0]
        .channels()
        .map(|c| {
            let t = c.target();
            (
                t.node().name().unwrap_or_default().to_string(),
                t.property(),
            )
        })
        .collect();
    use ::gltf::animation::Property as P;
    for b in &names {
        assert!(targets.contains(&(b.clone(), P::Translation)), "{b}");
        assert!(targets.contains(&(b.clone(), P::Rotation)), "{b}");
    }
    for s in ["skin", "skin_lbs", "springs"] {
        assert!(
            targets.contains(&(s.to_string(), P::MorphTargetWeights)),
            "{s}"
        );
    }
    assert_eq!(doc.buffers().count(), 1, "one buffer");
}

#[test]
fn the_weights_make_target_k_one_at_k_over_fps() {
    let run = simulate(&nape_format::sample::sample_model(), 0.3, true);
    let m = motion(&run, Some(20.0), &[Layer::Skin]);
    let n = m.times.len();
    assert_eq!(n, 7);
    let (doc, blob) = glb(&m);
    let anim = doc.animations().next().expect("animation");
    for c in anim.channels() {
        let r = c.reader(|_| Some(&blob[..]));
        let times: Vec<f32> = r.read_inputs().expect("inputs").collect();
        let want: Vec<f32> = (0..n).map(|k| (k as f64 / 20.0) as f32).collect();
        assert_eq!(times, want);
        let Some(::gltf::animation::util::ReadOutputs::MorphTargetWeights(w)) = r.read_outputs()
        else {
            panic!("weights")
        };
        let w: Vec<f32> = w.into_f32().collect();
        assert_eq!(w.len(), n * n);
        for k in 0..n {
            for j in 0..n {
                assert_eq!(w[k * n + j], if j == k { 1.0 } else { 0.0 });
            }
        }
    }
}

#[test]
fn morph_targets_are_the_recorded_positions_minus_the_base() {
    let run = simulate(&nape_format::sample::sample_model(), 0.5, true);
    let m = motion(&run, None, &all_layers());
    let (doc, blob) = glb(&m);
    let skin = mcap_rows(&run.trajectory, "/nape/skin_positions");
    let lbs = mcap_rows(&run.trajectory, "/nape/lbs/skin_positions");
    let mut moved = 0.0f64;
    for (name, rec) in [("skin", &skin), ("skin_lbs", &lbs)] {
        let prim = node(&doc, name)
            .mesh()
            .expect("mesh")
            .primitives()
            .next()
            .expect("p");
        let r = prim.reader(|_| Some(&blob[..]));
        let base: Vec<[f32; 3]> = r.read_positions().expect("positions").collect();
        let targets: Vec<Vec<[f32; 3]>> = r
            .read_morph_targets()
            .map(|(p, _, _)| p.expect("target positions").collect())
            .collect();
        assert_eq!(targets.len(), m.times.len());
        for (k, target) in targets.iter().enumerate() {
            let want = nearest(rec, k as f64 / 30.0);
            assert_eq!(target.len(), want.len());
            for ((t, b), w) in target.iter().zip(&base).zip(want) {
                let w = gltf::to_gltf(*w);
                for c in 0..3 {
                    let got = f64::from(b[c]) + f64::from(t[c]);
                    let tol = 2.0 * f64::from(f32::EPSILON) * w[c].abs().max(1.0);
                    assert!(
                        (got - w[c]).abs() <= tol,
                        "{name} frame {k}: {got} vs {}",
                        w[c]
                    );
                    moved = moved.max((w[c] - f64::from(b[c])).abs());
                }
            }
        }
    }
    assert!(
        moved > 1e-4,
        "the sample's skin moves ({moved} m), so the test can fail"
    );
}

#[test]
fn bone_channels_are_the_recorded_poses_in_gltf_axes() {
    let run = simulate(&nape_format::sample::sample_model(), 0.5, true);
    let m = motion(&run, None, &[Layer::Bones]);
    let (doc, blob) = glb(&m);
    let poses = mcap_poses(&run.trajectory);
    let anim = doc.animations().next().expect("animation");
    let mut turned = 0.0f64;
    for c in anim.channels() {
        let name = c.target().node().name().expect("named").to_string();
        let r = c.reader(|_| Some(&blob[..]));
        let times: Vec<f32> = r.read_inputs().expect("inputs").collect();
        match r.read_outputs().expect("outputs") {
            ::gltf::animation::util::ReadOutputs::Translations(t) => {
                for (tk, got) in times.iter().zip(t) {
                    let want = gltf::to_gltf(nearest(&poses, f64::from(*tk))[&name].0);
                    for c in 0..3 {
                        assert!((f64::from(got[c]) - want[c]).abs() < 1e-6, "{name}");
                    }
                }
            }
            ::gltf::animation::util::ReadOutputs::Rotations(q) => {
                for (tk, got) in times.iter().zip(q.into_f32()) {
                    let [x, y, z, w] = nearest(&poses, f64::from(*tk))[&name].1;
                    let want = gltf::rotation_to_gltf([w, x, y, z]);
                    let dot: f64 = (0..4).map(|c| f64::from(got[c]) * want[c]).sum();
                    assert!(dot.abs() > 1.0 - 1e-6, "{name}: {got:?} vs {want:?}");
                    turned = turned.max(1.0 - w.abs());
                }
            }
            _ => panic!("{name}: a bone channel other than translation and rotation"),
        }
    }
    assert!(
        turned > 1e-6,
        "the sample's skull turns, so the test can fail"
    );
}

#[test]
fn accessor_bounds_are_those_of_their_data() {
    let run = simulate(&nape_format::sample::sample_model(), 0.3, true);
    let m = motion(&run, None, &all_layers());
    let (doc, blob) = glb(&m);
    let mut checked = 0;
    for mesh in doc.meshes() {
        for p in mesh.primitives() {
            let r = p.reader(|_| Some(&blob[..]));
            let mut sets: Vec<(::gltf::Accessor<'_>, Vec<[f32; 3]>)> = vec![(
                p.get(&::gltf::Semantic::Positions).expect("positions"),
                r.read_positions().expect("p").collect(),
            )];
            for (t, data) in p.morph_targets().zip(r.read_morph_targets()) {
                sets.push((
                    t.positions().expect("target"),
                    data.0.expect("data").collect(),
                ));
            }
            for (acc, data) in sets {
                let lo: Vec<f64> = (0..3)
                    .map(|c| {
                        data.iter()
                            .map(|v| v[c])
                            .fold(f32::INFINITY, f32::min)
                            .into()
                    })
                    .collect();
                let hi: Vec<f64> = (0..3)
                    .map(|c| {
                        data.iter()
                            .map(|v| v[c])
                            .fold(f32::NEG_INFINITY, f32::max)
                            .into()
                    })
                    .collect();
                // as f32: serde_json's default parser may be an ulp off the f64 it wrote
                let num = |v: Option<serde_json::Value>| -> Vec<f64> {
                    v.expect("bounds")
                        .as_array()
                        .expect("array")
                        .iter()
                        .map(|x| f64::from(x.as_f64().expect("number") as f32))
                        .collect()
                };
                assert_eq!(num(acc.min()), lo);
                assert_eq!(num(acc.max()), hi);
                checked += 1;
            }
        }
    }
    assert!(checked > 20, "{checked}");
}

#[test]
fn without_a_recorded_lbs_skin_it_is_skinned_from_the_poses_as_nape_sim_does() {
    let model = nape_format::sample::sample_model();
    let with = motion(&simulate(&model, 0.3, true), None, &[Layer::Skin]);
    let without = motion(&simulate(&model, 0.3, false), None, &[Layer::Skin]);
    let lbs = |m: &Motion| {
        m.surfaces
            .iter()
            .find(|s| s.group == Group::SkinLbs)
            .map(|s| s.frames.clone())
            .expect("skin_lbs")
    };
    let (a, b) = (lbs(&with), lbs(&without));
    assert_eq!(a.len(), b.len());
    for (fa, fb) in a.iter().zip(&b) {
        for (p, q) in fa.iter().zip(fb) {
            for c in 0..3 {
                assert!((p[c] - q[c]).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn the_usd_exchange_holds_the_motion_in_nape_axes() {
    let run = simulate(&nape_format::sample::sample_model(), 0.3, true);
    let m = motion(&run, None, &all_layers());
    let bytes = usd::exchange(&m).expect("exchange");
    let st = safetensors::SafeTensors::deserialize(&bytes).expect("safetensors");
    let f64s = |name: &str| -> (Vec<usize>, Vec<f64>) {
        let t = st.tensor(name).expect(name);
        let v = t
            .data()
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8")))
            .collect();
        (t.shape().to_vec(), v)
    };
    let n = m.times.len();
    let (shape, times) = f64s("times");
    assert_eq!((shape, times), (vec![n], m.times.clone()));
    let (shape, tr) = f64s("bones.translation");
    assert_eq!(shape, vec![n, m.bones.len(), 3]);
    let (k, b) = (n - 1, 1);
    assert_eq!(
        &tr[(k * m.bones.len() + b) * 3..][..3],
        &m.bones[b].poses[k].translation
    );
    let skin = m
        .surfaces
        .iter()
        .position(|s| s.group == Group::Skin)
        .expect("skin");
    let (shape, pts) = f64s(&format!("surface.{skin}.points"));
    let v = m.surfaces[skin].frames[0].len();
    assert_eq!(shape, vec![n, v, 3]);
    assert_eq!(&pts[(k * v) * 3..][..3], &m.surfaces[skin].frames[k][0]);
    let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes).expect("metadata");
    let doc: serde_json::Value = serde_json::from_str(
        meta.metadata()
            .as_ref()
            .and_then(|x| x.get("nape-export"))
            .expect("document"),
    )
    .expect("json");
    assert_eq!(doc["scene"], "flexion");
    assert_eq!(doc["surfaces"][skin]["group"], "skin");
}

#[test]
fn a_model_that_did_not_make_the_trajectory_is_refused() {
    let model = nape_format::sample::sample_model();
    let run = simulate(&model, 0.2, true);
    let mut moved = model.clone();
    moved.skin.vertices[0][2] += 0.001;
    let mut renamed = model.clone();
    renamed.bodies[1].name = "someone-else".into();
    for (other, what) in [(moved, "rest skin"), (renamed, "does not have")] {
        let e = Trajectory::read(&run.trajectory, &other)
            .err()
            .expect("refused");
        assert!(matches!(e, ExportError::Mismatch(_)), "{e}");
        let text = e.to_string();
        assert!(
            text.contains("trajectory.mcap") && text.contains(what),
            "{text}"
        );
    }
}

#[test]
fn a_truncated_or_foreign_file_is_refused_naming_it() {
    let model = nape_format::sample::sample_model();
    let run = simulate(&model, 0.2, true);
    let bytes = std::fs::read(&run.trajectory).expect("mcap");
    let dir = tempfile::tempdir().expect("tempdir");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").expect("write");
    for p in [&cut, &junk, &dir.path().join("missing.mcap")] {
        let e = Trajectory::read(p, &model).err().expect("refused");
        assert!(matches!(e, ExportError::Input(_)), "{e}");
        assert!(e.to_string().contains(p.to_str().expect("utf-8")), "{e}");
    }
}

#[test]
fn layers_and_extensions_are_checked() {
    assert_eq!(
        Layer::parse_list("bones, skin,bones").expect("ok"),
        [Layer::Skin, Layer::Bones]
    );
    assert!(matches!(
        Layer::parse_list("skin,hair"),
        Err(ExportError::Usage(_))
    ));
    assert_eq!(
        Format::of(Path::new("a/motion.usdc")).expect("usdc"),
        Format::Usdc
    );
    assert!(matches!(
        Format::of(Path::new("motion.fbx")),
        Err(ExportError::Usage(_))
    ));
}

#[test]
fn a_single_recorded_frame_exports_one_frame_at_the_default_rate() {
    // what nape-sim leaves when the first step fails: the rest state alone, no LBS channel
    use nape_record::foxglove::{FrameTransform, FrameTransforms, Quaternion, Time, Vector3};
    let model = nape_format::sample::sample_model();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("one.mcap");
    let mut r = nape_record::McapRecorder::create(&path).expect("create");
    let raw = |rows| nape_record::RawLayout {
        rows,
        columns: 3,
        units: "m".into(),
        description: "test".into(),
    };
    let tf = r.add_frame_transforms("/tf").expect("tf");
    let skin = r
        .add_raw_channel("/nape/skin_positions", raw(model.skin.vertices.len()))
        .expect("skin");
    let fe_nodes: Vec<[f64; 3]> = model
        .fe_bodies
        .iter()
        .flat_map(|f| f.nodes.clone())
        .collect();
    let fe = r
        .add_raw_channel("/nape/fe_nodes", raw(fe_nodes.len()))
        .expect("fe");
    let transforms = model
        .bodies
        .iter()
        .map(|b| FrameTransform {
            timestamp: Time::default(),
            parent_frame_id: "world".into(),
            child_frame_id: b.name.clone(),
            translation: Vector3 {
                x: b.rest_pose.translation[0],
                y: b.rest_pose.translation[1],
                z: b.rest_pose.translation[2],
            },
            rotation: Quaternion::from_wxyz(b.rest_pose.rotation),
        })
        .collect();
    r.write_json(tf, 0.0, &FrameTransforms { transforms })
        .expect("write");
    r.write_raw(skin, 0.0, &model.skin.vertices).expect("write");
    r.write_raw(fe, 0.0, &fe_nodes).expect("write");
    r.finish().expect("finish");
    let t = Trajectory::read(&path, &model).expect("read");
    assert_eq!((t.len(), t.rate(), t.has_lbs()), (1, None, false));
    let m = Motion::build(&model, &t, None, &all_layers()).expect("motion");
    assert_eq!(
        (m.times.clone(), m.fps, m.recorded_fps),
        (vec![0.0], 30.0, None)
    );
    let lbs = m
        .surfaces
        .iter()
        .find(|s| s.group == Group::SkinLbs)
        .expect("skin_lbs");
    for (p, q) in lbs.frames[0].iter().zip(&model.skin.vertices) {
        let d = (0..3).map(|c| (p[c] - q[c]).abs()).fold(0.0, f64::max);
        assert!(
            d < 1e-12,
            "LBS at the rest poses is the rest skin: {p:?} {q:?}"
        );
    }
    let (doc, _) = glb(&m);
    assert_eq!(
        node(&doc, "skin")
            .mesh()
            .expect("mesh")
            .primitives()
            .next()
            .expect("p")
            .morph_targets()
            .count(),
        1
    );
}
