// The 3D view (three.js): path and reference in the paper's world frame (ENU, z up), the
// vehicle's body axes (FLU) from q_ENU/FLU, the body -> world quaternion, sign kept. three.js
// quaternions are (x, y, z, w) = (eps1, eps2, eps3, eta). Drawn on demand, not every frame.

import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const MAX_POINTS = 40000;

function lineOf(color, dashed) {
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute(
    "position",
    new THREE.BufferAttribute(new Float32Array(MAX_POINTS * 3), 3).setUsage(THREE.DynamicDrawUsage),
  );
  geometry.setDrawRange(0, 0);
  const material = dashed
    ? new THREE.LineDashedMaterial({ color, dashSize: 0.08, gapSize: 0.05 })
    : new THREE.LineBasicMaterial({ color });
  const line = new THREE.Line(geometry, material);
  line.frustumCulled = false;
  return line;
}

// Copy the points into the line's buffer; the line's box (userData.box) covers them.
function fill(line, points) {
  const attr = line.geometry.getAttribute("position");
  const a = attr.array;
  const box = new THREE.Box3();
  const v = new THREE.Vector3();
  let n = 0;
  const start = Math.max(0, points.length - MAX_POINTS);
  for (let i = start; i < points.length; i++) {
    const q = points[i];
    if (!q) continue;
    a[3 * n] = q[0];
    a[3 * n + 1] = q[1];
    a[3 * n + 2] = q[2];
    box.expandByPoint(v.set(q[0], q[1], q[2]));
    n++;
  }
  attr.needsUpdate = true;
  line.geometry.setDrawRange(0, n);
  line.userData.box = box;
  if (line.material.isLineDashedMaterial && n > 1) line.computeLineDistances();
  return n;
}

export class View3D {
  constructor(el) {
    this.el = el;
    this.ok = false;
    const canvas = document.createElement("canvas");
    const context = canvas.getContext("webgl2", { antialias: true });
    if (!context) {
      el.innerHTML = '<div class="nogl">the 3D view needs WebGL, which this browser does not offer</div>';
      return;
    }
    el.appendChild(canvas);
    this.renderer = new THREE.WebGLRenderer({ canvas, context, antialias: true });
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    this.renderer.setClearColor(0x1b212a);
    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(45, 1, 0.01, 1000);
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(4, -5, 4);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.addEventListener("change", () => this.render());
    this.controls.addEventListener("start", () => (this.userMoved = true));
    canvas.addEventListener("dblclick", () => {
      this.userMoved = false;
      this.frame();
    });
    this.userMoved = false;

    const grid = new THREE.GridHelper(10, 20, 0x3a4452, 0x262d37);
    grid.rotation.x = Math.PI / 2; // into the x-y plane (z = 0)
    this.grid = grid;
    this.scene.add(grid);
    this.scene.add(new THREE.AxesHelper(0.5)); // world x red (east), y green (north), z blue (up)

    this.path = lineOf(0x5fb3f0, false);
    this.ref = lineOf(0xf0a35f, true);
    this.ref.renderOrder = 1; // on top of the path it converges to
    this.ref.material.depthTest = false;
    this.scene.add(this.path, this.ref);

    this.vehicle = new THREE.Group();
    const body = new THREE.Mesh(
      new THREE.CylinderGeometry(0.12, 0.12, 0.03, 24),
      new THREE.MeshBasicMaterial({ color: 0xd8dee9 }),
    );
    body.rotation.x = Math.PI / 2; // cylinder axis along body z (thrust)
    this.vehicle.add(body, new THREE.AxesHelper(0.35));
    this.vehicle.visible = false;
    this.scene.add(this.vehicle);
    this.target = new THREE.Mesh(
      new THREE.SphereGeometry(0.05, 16, 12),
      new THREE.MeshBasicMaterial({ color: 0xf0a35f }),
    );
    this.target.visible = false;
    this.scene.add(this.target);

    new ResizeObserver(() => this.resize()).observe(el);
    this.ok = true;
    this.resize();
  }

  resize() {
    if (!this.ok) return;
    const w = Math.max(50, this.el.clientWidth);
    const h = Math.max(50, this.el.clientHeight);
    this.renderer.setSize(w, h, false);
    this.renderer.domElement.style.width = `${w}px`;
    this.renderer.domElement.style.height = `${h}px`;
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.render();
  }

  // Points of the path and the reference [m, ENU]; the vehicle at p with attitude q (ENU/FLU).
  setData(p, pd, pNow, pdNow, q) {
    if (!this.ok) return;
    this.points = fill(this.path, p);
    fill(this.ref, pd);
    if (pNow) {
      this.vehicle.position.set(pNow[0], pNow[1], pNow[2]);
      if (q) this.vehicle.quaternion.set(q[1], q[2], q[3], q[0]);
      this.vehicle.visible = true;
    }
    if (pdNow) {
      this.target.position.set(pdNow[0], pdNow[1], pdNow[2]);
      this.target.visible = true;
    }
    if (!this.userMoved) this.frame();
    this.render();
  }

  // Fit the camera to what there is to see (until the user turns the view; double-click resets).
  frame() {
    const box = new THREE.Box3();
    for (const obj of [this.path, this.ref]) {
      if (obj.userData.box) box.union(obj.userData.box);
    }
    if (box.isEmpty()) return;
    box.expandByPoint(new THREE.Vector3(0, 0, 0));
    const center = box.getCenter(new THREE.Vector3());
    const radius = Math.max(box.getSize(new THREE.Vector3()).length() / 2, 0.5);
    const dist = radius / Math.sin((this.camera.fov * Math.PI) / 360);
    const dir = new THREE.Vector3(0.55, -0.75, 0.45).normalize();
    this.camera.position.copy(center).addScaledVector(dir, dist * 0.8);
    this.controls.target.copy(center);
    this.camera.near = dist / 100;
    this.camera.far = dist * 100;
    this.camera.updateProjectionMatrix();
    const span = Math.ceil(Math.max(box.max.x - box.min.x, box.max.y - box.min.y, 2) + 2);
    const size = 2 * Math.ceil(span / 2);
    if (this.gridSize !== size) {
      this.scene.remove(this.grid);
      this.grid.geometry.dispose();
      this.grid.material.dispose();
      this.grid = new THREE.GridHelper(size, size * 2, 0x3a4452, 0x262d37);
      this.grid.rotation.x = Math.PI / 2;
      this.scene.add(this.grid);
      this.gridSize = size;
    }
    this.grid.position.set(Math.round(center.x), Math.round(center.y), 0);
    this.controls.update();
  }

  render() {
    if (this.ok) this.renderer.render(this.scene, this.camera);
  }
}
