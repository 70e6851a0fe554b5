// conformap's viewer: one surface, its sphere (and flat map) as one mesh that morphs between them.
// The page holds its data in <script id="conformap-data" type="application/json">; three.js comes
// from the import map, embedded (no network).
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const MAPS = {
  // colour stops (0..1) of matplotlib's viridis and coolwarm
  viridis: [[0.267, 0.005, 0.329], [0.283, 0.141, 0.458], [0.254, 0.265, 0.53], [0.207, 0.372, 0.553],
    [0.164, 0.471, 0.558], [0.128, 0.567, 0.551], [0.135, 0.659, 0.518], [0.267, 0.749, 0.441],
    [0.478, 0.821, 0.318], [0.741, 0.873, 0.15], [0.993, 0.906, 0.144]],
  coolwarm: [[0.230, 0.299, 0.754], [0.406, 0.537, 0.934], [0.602, 0.731, 0.999], [0.788, 0.845, 0.939],
    [0.866, 0.865, 0.865], [0.958, 0.769, 0.678], [0.958, 0.602, 0.481], [0.867, 0.396, 0.317],
    [0.706, 0.016, 0.150]],
};

const data = JSON.parse(document.getElementById("conformap-data").textContent);

async function bytes(b64) {
  // base64 of gzipped bytes: the browser's own fetch and DecompressionStream unpack them
  const packed = await fetch("data:application/octet-stream;base64," + b64);
  return new Response(packed.body.pipeThrough(new DecompressionStream("gzip"))).arrayBuffer();
}

function dequantise(q, lo, hi, width) {
  // 16-bit steps of the box [lo, hi] back to floats
  const out = new Float32Array(q.length);
  for (let i = 0; i < q.length; i++) {
    const c = i % width;
    out[i] = lo[c] + (q[i] / 65535) * (hi[c] - lo[c]);
  }
  return out;
}

function colourOf(map, t) {
  const stops = MAPS[map];
  const x = Math.min(Math.max(t, 0), 1) * (stops.length - 1);
  const k = Math.min(Math.floor(x), stops.length - 2);
  const f = x - k;
  return stops[k].map((a, c) => a + f * (stops[k + 1][c] - a));
}

function format(x) {
  return Number(x).toPrecision(4);
}

async function main() {
  const n = data.vertices;
  const states = [];
  for (const name of ["surface", "sphere", "flat"]) {
    const s = data.states[name];
    if (s) states.push(dequantise(new Uint16Array(await bytes(s.q)), s.lo, s.hi, 3));
  }
  const faces = new Uint32Array(await bytes(data.faces));
  // the input vertex of each drawn one: its own index, then the seam copies' sources
  const copies = new Uint32Array(await bytes(data.copies));
  const source = new Uint32Array(n);
  for (let i = 0; i < n - copies.length; i++) source[i] = i;
  source.set(copies, n - copies.length);
  const overlays = {};
  for (const o of data.overlays) overlays[o.name] = { ...o, values: new Float32Array(await bytes(o.values)) };

  const geometry = new THREE.BufferGeometry();
  const position = new THREE.BufferAttribute(new Float32Array(states[0]), 3);
  geometry.setAttribute("position", position);
  geometry.setAttribute("normal", new THREE.BufferAttribute(new Float32Array(3 * n), 3));
  geometry.setIndex(new THREE.BufferAttribute(faces, 1));
  const colour = new THREE.BufferAttribute(new Float32Array(3 * n).fill(1), 3);
  geometry.setAttribute("color", colour);
  let texture = null;
  if (data.uv) {
    const uv = data.uv;
    geometry.setAttribute("uv", new THREE.BufferAttribute(dequantise(new Uint16Array(await bytes(uv.q)), uv.lo, uv.hi, 2), 2));
    texture = await new THREE.TextureLoader().loadAsync(data.image);
    texture.colorSpace = THREE.SRGBColorSpace;
    texture.wrapS = THREE.RepeatWrapping;
    texture.anisotropy = 4;
  }

  const scene = new THREE.Scene();
  // the background: ?background=RRGGBB in the page's address, else a light grey-blue (not white: a
  // white texture stands out from it)
  const asked = new URLSearchParams(window.location.search).get("background");
  scene.background = new THREE.Color(/^[0-9a-f]{6}$/i.test(asked || "") ? "#" + asked : "#e9edf2");
  const material = new THREE.MeshLambertMaterial({ side: THREE.DoubleSide });
  const mesh = new THREE.Mesh(geometry, material);
  scene.add(mesh);
  scene.add(new THREE.AmbientLight(0xffffff, 1.2));
  const camera = new THREE.PerspectiveCamera(35, 1, 0.01, 100);
  const light = new THREE.DirectionalLight(0xffffff, 2.0);
  camera.add(light);
  light.position.set(0.4, 0.6, 1);
  scene.add(camera);
  camera.up.fromArray(data.up);
  camera.position.fromArray(data.front).multiplyScalar(4.5);
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio);
  document.getElementById("view").appendChild(renderer.domElement);
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.saveState();

  const seams = new THREE.LineSegments(
    new THREE.BufferGeometry().setAttribute("position", position).setIndex(
      new THREE.BufferAttribute(new Uint32Array(await bytes(data.seams)), 1)),
    new THREE.LineBasicMaterial({ color: 0xd62728 }));
  seams.visible = false;
  scene.add(seams);

  // normals of the surface with its seam copies welded, so that shading does not break at seams
  const welded = new Float32Array(3 * data.input_vertices);
  const normal = geometry.getAttribute("normal").array;
  function updateNormals() {
    const p = position.array;
    welded.fill(0);
    for (let f = 0; f < faces.length; f += 3) {
      const a = 3 * faces[f], b = 3 * faces[f + 1], c = 3 * faces[f + 2];
      const ux = p[b] - p[a], uy = p[b + 1] - p[a + 1], uz = p[b + 2] - p[a + 2];
      const vx = p[c] - p[a], vy = p[c + 1] - p[a + 1], vz = p[c + 2] - p[a + 2];
      const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
      for (let j = f; j < f + 3; j++) {
        const w = 3 * source[faces[j]];
        welded[w] += nx; welded[w + 1] += ny; welded[w + 2] += nz;
      }
    }
    for (let i = 0; i < n; i++) {
      const w = 3 * source[i];
      const len = Math.hypot(welded[w], welded[w + 1], welded[w + 2]) || 1;
      normal[3 * i] = welded[w] / len; normal[3 * i + 1] = welded[w + 1] / len; normal[3 * i + 2] = welded[w + 2] / len;
    }
    geometry.getAttribute("normal").needsUpdate = true;
  }

  const slider = document.getElementById("morph");
  slider.max = String(100 * (states.length - 1));
  function morph() {
    const t = Number(slider.value) / 100;
    const k = Math.min(Math.floor(t), states.length - 2);
    const f = t - k, a = states[k], b = states[k + 1], p = position.array;
    for (let i = 0; i < p.length; i++) p[i] = a[i] + f * (b[i] - a[i]);
    position.needsUpdate = true;
    updateNormals();
    geometry.computeBoundingSphere();
    geometry.computeBoundingBox();
    document.getElementById("morph-value").textContent = data.state_names[Math.round(t)] + " " + t.toFixed(2);
    draw();
  }

  const choice = document.getElementById("colour");
  for (const name of [...(texture ? ["texture"] : []), ...Object.keys(overlays)]) {
    choice.add(new Option(name === "texture" ? data.texture_name : overlays[name].label, name));
  }
  if (data.shown) choice.value = data.shown;
  function paint() {
    const o = overlays[choice.value];
    const bar = document.getElementById("bar");
    if (!o) {
      material.map = texture; material.vertexColors = false; bar.hidden = true;
    } else {
      material.map = null; material.vertexColors = true;
      const c = colour.array;
      for (let i = 0; i < n; i++) {
        const rgb = colourOf(o.colormap, (o.values[i] - o.lo) / (o.hi - o.lo));
        c[3 * i] = rgb[0]; c[3 * i + 1] = rgb[1]; c[3 * i + 2] = rgb[2];
      }
      colour.needsUpdate = true;
      bar.hidden = false;
      const stops = MAPS[o.colormap].map((s, k, all) =>
        `rgb(${s.map((x) => Math.round(255 * x)).join(",")}) ${(100 * k) / (all.length - 1)}%`);
      document.getElementById("bar-ramp").style.background = `linear-gradient(to right, ${stops.join(",")})`;
      document.getElementById("bar-lo").textContent = format(o.lo);
      document.getElementById("bar-hi").textContent = format(o.hi);
      document.getElementById("bar-name").textContent = o.label;
    }
    material.needsUpdate = true;
    draw();
  }

  const raycaster = new THREE.Raycaster();
  function pick(event) {
    const r = renderer.domElement.getBoundingClientRect();
    const at = new THREE.Vector2(((event.clientX - r.left) / r.width) * 2 - 1, -((event.clientY - r.top) / r.height) * 2 + 1);
    raycaster.setFromCamera(at, camera);
    const hit = raycaster.intersectObject(mesh)[0];
    const out = document.getElementById("pick");
    if (!hit) { out.textContent = "no vertex here"; return; }
    const corners = [hit.face.a, hit.face.b, hit.face.c];
    const dist = corners.map((k) => new THREE.Vector3().fromBufferAttribute(position, k).distanceTo(hit.point));
    const k = corners[dist.indexOf(Math.min(...dist))];
    // the map's own coordinates: the drawn state turned back into the map's frame (rows of data.frame)
    const s = states[1], R = data.frame, p = [s[3 * k], s[3 * k + 1], s[3 * k + 2]];
    const [x, y, z] = R.map((row) => row[0] * p[0] + row[1] * p[1] + row[2] * p[2]);
    const where = data.target === "sphere"
      ? [`latitude ${((Math.atan2(z, Math.hypot(x, y)) * 180) / Math.PI).toFixed(2)}°`,
        `longitude ${((Math.atan2(y, x) * 180) / Math.PI).toFixed(2)}°`]
      : [`${data.target} (${x.toFixed(4)}, ${y.toFixed(4)})`];
    const figures = Object.values(overlays).map((o) => `${o.label} ${format(o.values[k])}`);
    out.dataset.vertex = String(source[k]);
    out.dataset.output = String(k);
    out.textContent = [`vertex ${source[k]}`, ...where, ...figures].join(" · ");
  }
  let down = null;
  renderer.domElement.addEventListener("pointerdown", (e) => { down = [e.clientX, e.clientY]; });
  renderer.domElement.addEventListener("pointerup", (e) => {
    if (down && Math.hypot(e.clientX - down[0], e.clientY - down[1]) < 4) pick(e);
  });

  function resize() {
    const w = window.innerWidth, h = window.innerHeight;
    renderer.setSize(w, h);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    draw();
  }
  function draw() {
    renderer.render(scene, camera);
  }
  controls.addEventListener("change", draw);
  window.addEventListener("resize", resize);
  slider.addEventListener("input", morph);
  choice.addEventListener("change", paint);
  document.getElementById("wireframe").addEventListener("change", (e) => { material.wireframe = e.target.checked; draw(); });
  document.getElementById("seams").addEventListener("change", (e) => { seams.visible = e.target.checked; draw(); });
  document.getElementById("reset").addEventListener("click", () => { controls.reset(); draw(); });

  // for tests and scripts: where an output vertex is on the screen now (CSS pixels)
  window.conformapView = {
    screenOf(k) {
      const v = new THREE.Vector3().fromBufferAttribute(position, k).project(camera);
      const r = renderer.domElement.getBoundingClientRect();
      return [r.left + ((v.x + 1) / 2) * r.width, r.top + ((1 - v.y) / 2) * r.height];
    },
  };
  resize();
  morph();
  paint();
  document.body.dataset.ready = String(performance.now());
}

main().catch((e) => {
  document.getElementById("pick").textContent = "the viewer failed: " + e;
  console.error(e);
});
