// The scan's web copy (web.glb, made by the analysis) in three.js: turn, zoom, and an
// overlay of the saliency the analysis computed on the same vertices (_SALIENCY).
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const box = document.getElementById("viewer");
const canvas = document.getElementById("viewer-canvas");
const note = document.getElementById("viewer-note");
const toggle = document.getElementById("saliency-toggle");
const started = performance.now();

const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf4f1ea);
scene.add(new THREE.HemisphereLight(0xffffff, 0x8d8678, 1.6));
const key = new THREE.DirectionalLight(0xffffff, 1.8);
scene.add(key);
const camera = new THREE.PerspectiveCamera(35, 1, 0.001, 1000);
const controls = new OrbitControls(camera, canvas);
controls.enableDamping = true;
controls.listenToKeyEvents(canvas);  // arrow keys turn the model when the canvas has focus

function resize() {
  const width = canvas.clientWidth, height = canvas.clientHeight;
  renderer.setSize(width, height, false);
  camera.aspect = width / Math.max(1, height);
  camera.updateProjectionMatrix();
}

// warm = salient, as in the analysis's saliency picture: blue, cyan, yellow, red
function saliencyColours(values) {
  const stops = [[0.17, 0.30, 0.75], [0.3, 0.75, 0.85], [0.98, 0.85, 0.3], [0.85, 0.15, 0.1]];
  // the stops are sRGB; the renderer expects linear colours and converts them back
  const linear = stops.map((rgb) => rgb.map((c) => (c <= 0.04045 ? c / 12.92 : ((c + 0.055) / 1.055) ** 2.4)));
  const colours = new Float32Array(values.length * 3);
  for (let i = 0; i < values.length; i++) {
    const t = Math.max(0, Math.min(1, values[i])) * (stops.length - 1);
    const j = Math.min(stops.length - 2, Math.floor(t)), f = t - j;
    for (let c = 0; c < 3; c++) colours[3 * i + c] = linear[j][c] * (1 - f) + linear[j + 1][c] * f;
  }
  return new THREE.BufferAttribute(colours, 3);
}

// The analysis's best view, from the scan's frame into the web copy's (the rotation the
// copy records in its extras): the page opens on what the analysis found most telling.
async function bestDirection(extras) {
  try {
    const analysis = await (await fetch(box.dataset.analysis, { headers: { Accept: "application/json" } })).json();
    const d = analysis.summary && analysis.summary.best_view && analysis.summary.best_view.direction;
    const r = extras && extras.rotation;
    if (!d || !r) return new THREE.Vector3(0, 0, 1);
    const turned = new THREE.Vector3(
      r[0][0] * d[0] + r[0][1] * d[1] + r[0][2] * d[2],
      r[1][0] * d[0] + r[1][1] * d[1] + r[1][2] * d[2],
      r[2][0] * d[0] + r[2][1] * d[1] + r[2][2] * d[2]);
    return turned.lengthSq() > 0 ? turned.normalize() : new THREE.Vector3(0, 0, 1);
  } catch {
    return new THREE.Vector3(0, 0, 1);
  }
}

let home = null;
// Far enough back that the box's corners, seen along ``direction``, fill the canvas with a
// margin (a bounding sphere would leave a long moulding a thin line in the middle).
function frame(object, direction) {
  const box3 = new THREE.Box3().setFromObject(object);
  const centre = box3.getCenter(new THREE.Vector3());
  const up = Math.abs(direction.y) > 0.99 ? new THREE.Vector3(0, 0, -1) : new THREE.Vector3(0, 1, 0);
  const right = new THREE.Vector3().crossVectors(up, direction).normalize();
  const upward = new THREE.Vector3().crossVectors(direction, right).normalize();
  const tan = Math.tan(THREE.MathUtils.degToRad(camera.fov / 2));
  let distance = 0;
  for (const x of [box3.min.x, box3.max.x]) for (const y of [box3.min.y, box3.max.y]) for (const z of [box3.min.z, box3.max.z]) {
    const corner = new THREE.Vector3(x, y, z).sub(centre);
    const depth = corner.dot(direction);
    distance = Math.max(distance,
      depth + Math.abs(corner.dot(upward)) / tan,
      depth + Math.abs(corner.dot(right)) / (tan * camera.aspect));
  }
  distance *= 1.15;
  camera.near = distance / 100;
  camera.far = distance * 10;
  camera.up.copy(up);
  home = { target: centre, position: centre.clone().addScaledVector(direction, distance) };
  reset();
}
function reset() {
  camera.position.copy(home.position);
  controls.target.copy(home.target);
  camera.updateProjectionMatrix();
  controls.update();
}

new GLTFLoader().load(box.dataset.src, async (gltf) => {
  const own = [], salient = [];
  gltf.scene.traverse((node) => {
    if (!node.isMesh) return;
    const geometry = node.geometry;
    if (!geometry.attributes.normal) geometry.computeVertexNormals();
    own.push([geometry, geometry.attributes.color]);
    if (geometry.attributes._saliency) salient.push([geometry, saliencyColours(geometry.attributes._saliency.array)]);
    node.material = new THREE.MeshStandardMaterial({ vertexColors: !!geometry.attributes.color, roughness: 0.85, metalness: 0 });
  });
  toggle.disabled = salient.length === 0;
  toggle.addEventListener("change", () => {
    for (const [geometry, colours] of toggle.checked ? salient : own) geometry.setAttribute("color", colours);
    box.dataset.overlay = toggle.checked ? "saliency" : "colour";
  });
  scene.add(gltf.scene);
  resize();
  frame(gltf.scene, await bestDirection(gltf.scene.userData));
  note.textContent = "";
  note.hidden = true;
  renderer.setAnimationLoop(() => {
    key.position.copy(camera.position);
    controls.update();
    renderer.render(scene, camera);
    if (box.dataset.state !== "ready") {
      box.dataset.state = "ready";
      box.dataset.readyMs = String(Math.round(performance.now() - started));
    }
  });
}, undefined, (error) => {
  box.dataset.state = "failed";
  note.textContent = `The 3D model could not be loaded: ${error.message || error}`;
});

document.getElementById("reset-view").addEventListener("click", () => home && reset());
window.addEventListener("resize", resize);
