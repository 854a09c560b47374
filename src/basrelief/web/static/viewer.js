// The relief in metal, with three.js (vendored under /static/vendor/three, MIT): the job's preview solid
// (the mesh's outline, base, rim and die on a coarser grid, in mm), a physically based metal lit by a
// room environment and one key light the user can move, orbit controls with damping, true scale by
// default with an exaggeration the user picks, and the view saved as a PNG.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { RoomEnvironment } from "three/addons/environments/RoomEnvironment.js";
import { toCreasedNormals } from "three/addons/utils/BufferGeometryUtils.js";

// Base colours are linear reflectances at normal incidence (F0) of the polished metals; a struck
// medal is not a mirror, hence the roughness.
export const METALS = {
  gold: { color: [1.0, 0.766, 0.336], roughness: 0.3 },
  silver: { color: [0.962, 0.949, 0.922], roughness: 0.26 },
  bronze: { color: [0.714, 0.428, 0.181], roughness: 0.38 },
};
const MAGIC = 0x314d5242; // "BRM1" read little-endian
const ROTATE_SPEED = 0.25; // OrbitControls' default 1.0 turns a plaque edge-on in ~230 px of drag
const CREASE = (60 * Math.PI) / 180; // edges sharper than this stay sharp (the walls, the rim), the rest is smooth
const KEY = 3.2; // the key light's intensity at the default elevation and below
const KEY_FULL_EL = 35; // degrees: above this the key dims (see keyIntensity)
// The key's highest elevation, degrees: near 90° the field, lit from the camera's side, turns white all over;
// at 70° it keeps its gold and its shading (bench/README.md, "Tuning record").
export const MAX_ELEVATION = 70;
// The viewer's CSS background (app.css, .viewer), painted under a saved view so the PNG is opaque.
const BACKDROP = { inner: "#2c2d30", outer: "#18191b", at: [0.5, 0.4], stop: 0.75 };

/** The preview's bytes (see basrelief.web.jobs.preview_bytes) as an indexed BufferGeometry in mm. */
export function parsePreview(buffer) {
  const head = new DataView(buffer, 0, 12);
  if (head.getUint32(0, true) !== MAGIC) throw new Error("not a basrelief preview");
  const nv = head.getUint32(4, true), nf = head.getUint32(8, true);
  if (buffer.byteLength !== 12 + nv * 12 + nf * 12) throw new Error("the preview is truncated");
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute("position", new THREE.BufferAttribute(new Float32Array(buffer, 12, nv * 3), 3));
  geometry.setIndex(new THREE.BufferAttribute(new Uint32Array(buffer, 12 + nv * 12, nf * 3), 1));
  return geometry;
}

/** A canvas of the given size painted with the viewer's background gradient. */
function backdrop(w, h) {
  const out = document.createElement("canvas");
  out.width = w;
  out.height = h;
  const ctx = out.getContext("2d");
  const cx = BACKDROP.at[0] * w, cy = BACKDROP.at[1] * h;
  const r = Math.hypot(Math.max(cx, w - cx), Math.max(cy, h - cy)); // CSS's farthest corner
  const g = ctx.createRadialGradient(cx, cy, 0, cx, cy, r);
  g.addColorStop(0, BACKDROP.inner);
  g.addColorStop(BACKDROP.stop, BACKDROP.outer);
  ctx.fillStyle = g;
  ctx.fillRect(0, 0, w, h);
  return out;
}

export function createViewer(canvas) {
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, alpha: true });
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  renderer.outputColorSpace = THREE.SRGBColorSpace;
  renderer.toneMapping = THREE.NeutralToneMapping; // keeps the metals' hue (ACES bleaches gold to cream)
  renderer.toneMappingExposure = 1.0;

  const scene = new THREE.Scene();
  const pmrem = new THREE.PMREMGenerator(renderer);
  scene.environment = pmrem.fromScene(new RoomEnvironment(), 0.04).texture;
  scene.environmentIntensity = 0.22; // the key light, not the room, draws the relief's shadows and highlights

  const camera = new THREE.PerspectiveCamera(30, 1, 0.1, 10000);
  const controls = new OrbitControls(camera, canvas);
  controls.enableDamping = true;
  controls.dampingFactor = 0.09;
  controls.rotateSpeed = ROTATE_SPEED;
  controls.zoomSpeed = 0.8;
  controls.minPolarAngle = Math.PI * 0.08; // never under or behind the plaque: it lies in x-y, facing +z
  controls.maxPolarAngle = Math.PI * 0.92;
  controls.minAzimuthAngle = -Math.PI * 0.45;
  controls.maxAzimuthAngle = Math.PI * 0.45;

  const key = new THREE.DirectionalLight(0xfff6ea, KEY);
  scene.add(key, key.target);
  const material = new THREE.MeshStandardMaterial({ metalness: 1.0, roughness: 0.3 });
  let mesh = null, size = new THREE.Vector3(1, 1, 1), exaggeration = 1, light = { az: 135, el: 35 };
  const view = { onlight: null };

  function resize() {
    const w = canvas.clientWidth || 1, h = canvas.clientHeight || 1;
    if (canvas.width !== Math.round(w * renderer.getPixelRatio()) || canvas.height !== Math.round(h * renderer.getPixelRatio())) {
      renderer.setSize(w, h, false);
      camera.aspect = w / h;
      camera.updateProjectionMatrix();
    }
  }

  // The key light: azimuth round the plaque's normal (0 = from the right, 90 = from above), elevation
  // above its plane; it follows the plaque, not the camera.
  function placeLight() {
    const az = THREE.MathUtils.degToRad(light.az), el = THREE.MathUtils.degToRad(light.el);
    const d = Math.max(size.x, size.y) * 3;
    key.position.set(Math.cos(el) * Math.cos(az) * d, Math.cos(el) * Math.sin(az) * d, Math.sin(el) * d);
    key.target.position.set(0, 0, 0);
    key.intensity = keyIntensity(light.el);
  }

  // A high key is mirrored by the flat field straight into a camera in front of it: the gold washes out
  // to cream. Above 35° the key dims (with the square of the field's sin(elevation)), and it never goes
  // above MAX_ELEVATION, where even a dimmed highlight covers the whole field.
  function keyIntensity(elevation) {
    const rad = THREE.MathUtils.degToRad;
    return KEY * Math.min(1, (Math.sin(rad(KEY_FULL_EL)) / Math.sin(rad(elevation))) ** 2);
  }

  // The camera that shows the whole solid with a margin, from yaw/pitch degrees off the front.
  function frame(yaw, pitch) {
    resize();
    const vfov = THREE.MathUtils.degToRad(camera.fov);
    const hfov = 2 * Math.atan(Math.tan(vfov / 2) * camera.aspect);
    const margin = 1.3; // room round the solid, also for its near edge growing in perspective when tilted
    const dist = margin * Math.max(size.y / 2 / Math.tan(vfov / 2), size.x / 2 / Math.tan(hfov / 2)) + size.z * exaggeration;
    const y = THREE.MathUtils.degToRad(yaw), p = THREE.MathUtils.degToRad(pitch);
    const target = new THREE.Vector3(0, 0, (size.z * exaggeration) / 2);
    camera.up.set(0, 1, 0);
    camera.position.set(target.x + dist * Math.sin(y) * Math.cos(p), target.y - dist * Math.sin(p), target.z + dist * Math.cos(y) * Math.cos(p));
    camera.near = dist / 100;
    camera.far = dist * 20;
    camera.updateProjectionMatrix();
    controls.target.copy(target);
    controls.minDistance = dist * 0.2;
    controls.maxDistance = dist * 4;
    controls.update();
  }

  function setMesh(buffer) {
    const indexed = parsePreview(buffer);
    const geometry = toCreasedNormals(indexed, CREASE);
    indexed.dispose();
    geometry.computeBoundingBox();
    const box = geometry.boundingBox;
    box.getSize(size);
    if (mesh) { scene.remove(mesh); mesh.geometry.dispose(); }
    mesh = new THREE.Mesh(geometry, material);
    mesh.scale.set(1, 1, exaggeration);
    scene.add(mesh);
    placeLight();
    frame(-14, 10);
    view.hasRelief = true;
    return { size_mm: [size.x, size.y, size.z], triangles: geometry.attributes.position.count / 3 };
  }

  function clear() {
    if (mesh) { scene.remove(mesh); mesh.geometry.dispose(); mesh = null; }
    view.hasRelief = false;
  }

  function setMaterial(name) {
    const m = METALS[name] || METALS.gold;
    material.color.setRGB(m.color[0], m.color[1], m.color[2]);
    material.roughness = m.roughness;
    material.needsUpdate = true;
  }

  function setLight(az, el) {
    light = { az: ((az % 360) + 360) % 360, el: Math.max(5, Math.min(MAX_ELEVATION, el)) };
    placeLight();
    if (view.onlight) view.onlight(light.az, light.el);
  }

  function setExaggeration(k) {
    exaggeration = k;
    if (mesh) mesh.scale.set(1, 1, k);
  }

  // Shift-drag moves the light: the drag's direction on the screen is where the light comes from.
  let lightDrag = null;
  canvas.addEventListener("pointerdown", (e) => {
    if (!e.shiftKey) return;
    lightDrag = { x: e.clientX, y: e.clientY, az: light.az, el: light.el };
    controls.enabled = false;
    canvas.setPointerCapture(e.pointerId);
    e.preventDefault();
  }, { capture: true });
  canvas.addEventListener("pointermove", (e) => {
    if (!lightDrag) return;
    setLight(lightDrag.az - (e.clientX - lightDrag.x) * 0.5, lightDrag.el - (e.clientY - lightDrag.y) * 0.3);
  });
  const endLightDrag = () => { if (lightDrag) { lightDrag = null; controls.enabled = true; } };
  canvas.addEventListener("pointerup", endLightDrag);
  canvas.addEventListener("pointercancel", endLightDrag);

  // Render only while something moves (damping settles in about a second), not 60 frames a second forever.
  let frames = 0;
  controls.addEventListener("change", () => { frames = Math.max(frames, 2); });
  function tick() {
    resize();
    const moved = controls.update();
    if (moved || frames > 0) {
      renderer.render(scene, camera);
      frames = Math.max(0, frames - 1);
    }
    requestAnimationFrame(tick);
  }
  const redraw = () => { frames = Math.max(frames, 2); };
  for (const f of ["setMaterial", "setLight", "setExaggeration", "setMesh", "clear"]) {
    const inner = { setMaterial, setLight, setExaggeration, setMesh, clear }[f];
    view[f] = (...args) => { const r = inner(...args); redraw(); return r; };
  }
  new ResizeObserver(redraw).observe(canvas);

  view.front = () => { frame(0, 0); redraw(); };
  view.resetView = () => { frame(-14, 10); redraw(); };
  view.hasRelief = false;
  // The current view as a PNG blob, drawn at twice the canvas resolution (up to 4096 px wide), on the
  // viewer's own backdrop: the canvas is transparent (the page's gradient shows through it), a file is not.
  view.snapshot = () => new Promise((resolve) => {
    const w = canvas.clientWidth, h = canvas.clientHeight, ratio = renderer.getPixelRatio();
    const scale = Math.min(2, 4096 / w);
    renderer.setPixelRatio(scale);
    renderer.setSize(w, h, false);
    renderer.render(scene, camera);
    const flat = backdrop(canvas.width, canvas.height);
    flat.getContext("2d").drawImage(canvas, 0, 0); // in the same task as the render: the buffer is still there
    renderer.setPixelRatio(ratio);
    renderer.setSize(w, h, false);
    redraw();
    flat.toBlob(resolve, "image/png");
  });
  view.state = () => ({ az: light.az, el: light.el, exaggeration, size_mm: [size.x, size.y, size.z],
    camera: camera.position.toArray(), hasRelief: view.hasRelief });

  setMaterial("gold");
  setLight(light.az, light.el);
  requestAnimationFrame(tick);
  return view;
}
