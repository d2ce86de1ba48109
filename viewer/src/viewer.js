// nape's motion viewer (report/viewer.html, docs/report.md "The viewer"). Plays each scene's
// motion.glb (the layout nape-export writes: top-level nodes `bones`, `muscles`, `skin`,
// `skin_lbs` and optionally `springs`; bones animated by TRS, per-frame shapes as morph
// targets keyed by one animation named after the scene) with three.js's GLTFLoader and
// AnimationMixer. The page opens from disk: the glb files come as base64 in classic scripts
// (`viewer-data/<scene>.glb.js`, which call `napeViewerData`), since Chromium refuses fetch()
// of file:// URLs. Nothing is requested from the network.

import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

/** The layers a motion.glb carries, by top-level node name, with how they are drawn. */
const LAYERS = {
  bones: { color: 0xe8dfc4, opacity: 1 },
  muscles: { color: 0xb8342a, opacity: 1 },
  skin: { color: 0xe2a47c, opacity: 0.6 },
  skin_lbs: { color: 0x4f7fd6, opacity: 0.6 },
  springs: { color: 0x2e8b57, opacity: 1 },
};

const BACKGROUND = 0xf4f4f4;

const $ = (id) => document.getElementById(id);

/** The page's state: the scene list, the loaded scene and the animation. */
const state = {
  scenes: JSON.parse($('nape-scenes').textContent),
  pending: new Map(), // scene name -> resolve(base64) of a data script being loaded
  glb: new Map(), // scene name -> its glb bytes, once loaded
  loaded: null, // { name, root, layers, mixer, action, times }
  playing: true,
  loadToken: 0,
};

let renderer;
try {
  renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
} catch (e) {
  $('status').textContent = `This browser cannot draw WebGL: ${e.message ?? e}`;
  document.body.dataset.state = 'error';
  throw e;
}
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setClearColor(BACKGROUND, 1);
$('view').appendChild(renderer.domElement);

const scene = new THREE.Scene();
scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8070, 1.2));
const camera = new THREE.PerspectiveCamera(30, 1, 0.001, 100);
const headlight = new THREE.DirectionalLight(0xffffff, 1.8);
headlight.position.set(0.3, 0.5, 1);
camera.add(headlight);
scene.add(camera);
const controls = new OrbitControls(camera, renderer.domElement);
controls.enableDamping = false;
const clock = new THREE.Clock();

/** Sets the page's status line and `body[data-state]` (the browser test waits on it). */
function status(text, pageState) {
  $('status').textContent = text;
  document.body.dataset.state = pageState;
}

/** Called by each `viewer-data/<scene>.glb.js` with the scene's glb as base64. */
window.napeViewerData = (name, base64) => {
  const resolve = state.pending.get(name);
  if (resolve) {
    state.pending.delete(name);
    resolve(base64);
  }
};

/** Loads a scene's data script (once) and returns its glb bytes. */
function sceneBytes(entry) {
  if (state.glb.has(entry.name)) return Promise.resolve(state.glb.get(entry.name));
  return new Promise((resolve, reject) => {
    state.pending.set(entry.name, resolve);
    const s = document.createElement('script');
    s.src = entry.data;
    s.onerror = () => {
      state.pending.delete(entry.name);
      reject(new Error(`${entry.data} could not be loaded`));
    };
    document.head.appendChild(s);
  }).then((base64) => {
    const bin = atob(base64);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    state.glb.set(entry.name, bytes.buffer);
    return bytes.buffer;
  });
}

/** Replaces the materials of one layer with the viewer's colour for it. */
function paint(layer, root) {
  const style = LAYERS[layer];
  root.traverse((o) => {
    if (o.isMesh) {
      const flat = !o.geometry.getAttribute('normal');
      o.material = new THREE.MeshLambertMaterial({
        color: style.color,
        side: THREE.DoubleSide,
        transparent: style.opacity < 1,
        opacity: style.opacity,
        depthWrite: style.opacity >= 1,
        flatShading: flat,
      });
      o.renderOrder = style.opacity < 1 ? 1 : 0;
      o.frustumCulled = false; // morphed shapes leave the rest bounds
    } else if (o.isLine || o.isLineSegments) {
      o.material = new THREE.LineBasicMaterial({ color: style.color });
      o.frustumCulled = false;
    }
  });
}

/** The keyframe times of a clip: those of its longest track (the frames). */
function frameTimes(clip) {
  let times = new Float32Array([0]);
  for (const t of clip.tracks) if (t.times.length > times.length) times = t.times;
  return times;
}

/** The frame shown at time `t`: the last keyframe at or before it. */
function frameAt(times, t) {
  let lo = 0;
  let hi = times.length - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (times[mid] <= t + 1e-6) lo = mid;
    else hi = mid - 1;
  }
  return lo;
}

/** Points the camera at the loaded model from the subject's right and front (glTF axes: +Y
 * up, +Z the subject's front, +X their left), framing its rest bounds. */
function frameCamera(root) {
  const box = new THREE.Box3().setFromObject(root);
  if (box.isEmpty()) return;
  const centre = box.getCenter(new THREE.Vector3());
  const radius = box.getBoundingSphere(new THREE.Sphere()).radius;
  const dist = radius / Math.sin(THREE.MathUtils.degToRad(camera.fov / 2)) * 0.8;
  const dir = new THREE.Vector3(-1, 0.2, 0.6).normalize();
  camera.near = dist / 100;
  camera.far = dist * 10;
  camera.position.copy(centre).addScaledVector(dir, dist);
  camera.updateProjectionMatrix();
  controls.target.copy(centre);
  controls.update();
}

/** Loads and shows one scene. */
async function showScene(name) {
  const entry = state.scenes.find((s) => s.name === name);
  const token = ++state.loadToken;
  if (state.loaded) {
    scene.remove(state.loaded.root);
    state.loaded.mixer.stopAllAction();
    state.loaded = null;
  }
  if (!entry || !entry.data) {
    status(entry ? `${name}: ${entry.missing}` : `no scene ${name}`, 'empty');
    updateFrame();
    return;
  }
  status(`loading ${name} (${(entry.bytes / 1e6).toFixed(1)} MB)…`, 'loading');
  try {
    const buffer = await sceneBytes(entry);
    const gltf = await new GLTFLoader().parseAsync(buffer, '');
    if (token !== state.loadToken) return;
    const root = gltf.scene;
    const layers = {};
    for (const child of root.children) {
      if (child.name in LAYERS) {
        layers[child.name] = child;
        paint(child.name, child);
      }
    }
    const missing = ['bones', 'skin'].filter((l) => !layers[l]);
    if (missing.length) throw new Error(`${entry.data}: no top-level node ${missing.join(', ')}`);
    const clip = gltf.animations.find((a) => a.name === name) ?? gltf.animations[0];
    if (!clip) throw new Error(`${entry.data}: no animation`);
    const mixer = new THREE.AnimationMixer(root);
    const action = mixer.clipAction(clip);
    action.play();
    const times = frameTimes(clip);
    scene.add(root);
    state.loaded = { name, root, layers, mixer, action, times };
    const slider = $('timeline');
    slider.max = String(times.length - 1);
    $('layer-springs').disabled = !layers.springs;
    $('layer-muscles').disabled = !layers.muscles;
    $('layer-skin_lbs').disabled = !layers.skin_lbs;
    mixer.update(0);
    frameCamera(root);
    status(`${name}: ${times.length} frames, ${clip.duration.toFixed(2)} s`, 'ready');
  } catch (e) {
    if (token !== state.loadToken) return;
    console.error(`nape viewer: ${name}: ${e.message ?? e}`);
    status(`${name}: ${e.message ?? e}`, 'error');
  }
  updateFrame();
}

/** Shows the current frame in `#frame` and on the timeline. */
function updateFrame() {
  const l = state.loaded;
  if (!l) {
    $('frame').textContent = '– / –';
    return;
  }
  const i = frameAt(l.times, l.action.time);
  $('frame').textContent = `${i + 1} / ${l.times.length}`;
  $('time').textContent = `t = ${l.action.time.toFixed(3)} s`;
  $('timeline').value = String(i);
}

/** Whether the layer's toggle is on (and the layer exists). */
function on(layer) {
  const box = $(`layer-${layer}`);
  return box.checked && !box.disabled;
}

/** Shows exactly the layers of one view. */
function showLayers(which) {
  const l = state.loaded;
  for (const [name, node] of Object.entries(l.layers)) {
    let visible = on(name);
    if (which === 'physics' && name === 'skin_lbs') visible = false;
    if (which === 'lbs' && name === 'skin') visible = false;
    node.visible = visible;
  }
}

function render() {
  const el = $('view');
  const w = el.clientWidth;
  const h = el.clientHeight;
  if (renderer.domElement.width !== Math.floor(w * renderer.getPixelRatio()) ||
      renderer.domElement.height !== Math.floor(h * renderer.getPixelRatio())) {
    renderer.setSize(w, h, false);
  }
  const beside = $('beside').checked && state.loaded;
  $('labels').hidden = !beside;
  renderer.setScissorTest(true);
  if (!state.loaded) {
    renderer.setViewport(0, 0, w, h);
    renderer.setScissor(0, 0, w, h);
    renderer.clear();
    return;
  }
  if (beside) {
    const half = Math.floor(w / 2);
    camera.aspect = half / h;
    camera.updateProjectionMatrix();
    for (const [x, which] of [[0, 'physics'], [half, 'lbs']]) {
      showLayers(which);
      renderer.setViewport(x, 0, half, h);
      renderer.setScissor(x, 0, half, h);
      renderer.render(scene, camera);
    }
  } else {
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    showLayers('all');
    renderer.setViewport(0, 0, w, h);
    renderer.setScissor(0, 0, w, h);
    renderer.render(scene, camera);
  }
}

function tick() {
  const dt = clock.getDelta();
  const l = state.loaded;
  if (l && state.playing) {
    l.mixer.update(dt);
    updateFrame();
  }
  render();
  requestAnimationFrame(tick);
}

function setPlaying(p) {
  state.playing = p;
  $('play').textContent = p ? 'Pause' : 'Play';
}

function init() {
  const picker = $('scene');
  for (const s of state.scenes) {
    const o = document.createElement('option');
    o.value = s.name;
    o.textContent = s.data ? s.name : `${s.name} (no motion)`;
    picker.appendChild(o);
  }
  picker.addEventListener('change', () => showScene(picker.value));
  $('play').addEventListener('click', () => setPlaying(!state.playing));
  $('timeline').addEventListener('input', (ev) => {
    const l = state.loaded;
    if (!l) return;
    setPlaying(false);
    l.action.time = l.times[Number(ev.target.value)];
    l.mixer.update(0);
    updateFrame();
  });
  if (!state.scenes.length) {
    status('This report has no simulated scene.', 'empty');
    updateFrame();
  } else {
    const wanted = new URLSearchParams(window.location.search).get('scene');
    const first = state.scenes.find((s) => s.name === wanted) ??
      state.scenes.find((s) => s.data) ?? state.scenes[0];
    picker.value = first.name;
    showScene(first.name);
  }
  requestAnimationFrame(tick);
}

init();
