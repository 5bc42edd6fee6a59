// 3D view: the robot drawn from its summary's visuals at poses from POST /fk (frames: true).
// URDF is Z-up, so the camera's up is +Z. Links whose visuals are meshes (never loaded) or
// absent show as a skeleton (segments between joint origins) with small axis triads.

import * as THREE from '../vendor/three/three.module.js';
import { OrbitControls } from '../vendor/three/addons/controls/OrbitControls.js';
import { CSS2DObject, CSS2DRenderer } from '../vendor/three/addons/renderers/CSS2DRenderer.js';

/** Distinct colours for overlaid solutions. */
export const PALETTE = ['#e6194b', '#3cb44b', '#4363d8', '#f58231', '#911eb4', '#00a3c4', '#f032e6', '#8a9a00'];

const DEFAULT_COLOR = '#9aa3b2';

/** A 4×4 row-major array of rows as a three.js matrix. */
function toMatrix(rows) {
  const m = new THREE.Matrix4();
  m.set(...rows[0], ...rows[1], ...rows[2], ...rows[3]);
  return m;
}

function originMatrix(origin) {
  const [roll, pitch, yaw] = origin.rpy;
  const q = new THREE.Quaternion().setFromEuler(new THREE.Euler(roll, pitch, yaw, 'ZYX'));
  return new THREE.Matrix4().compose(new THREE.Vector3(...origin.xyz), q, new THREE.Vector3(1, 1, 1));
}

function primitiveGeometry(g) {
  switch (g.type) {
    case 'box':
      return new THREE.BoxGeometry(...g.size);
    case 'cylinder': {
      const geometry = new THREE.CylinderGeometry(g.radius, g.radius, g.length, 32);
      geometry.rotateX(Math.PI / 2); // three's cylinders run along Y, URDF's along Z
      return geometry;
    }
    case 'capsule': {
      const geometry = new THREE.CapsuleGeometry(g.radius, g.length, 8, 24);
      geometry.rotateX(Math.PI / 2);
      return geometry;
    }
    case 'sphere':
      return new THREE.SphereGeometry(g.radius, 24, 16);
    default:
      return null; // meshes are never fetched
  }
}

/** One drawing of the robot: solid, or translucent in one colour for overlays. */
class RobotDrawing {
  constructor(summary, { color = null, opacity = 1, triadSize = 0.05 } = {}) {
    // `triadSize` (m) also sets the skeleton's thickness.
    this.summary = summary;
    this.group = new THREE.Group();
    this.links = new Map();
    this.materials = [];
    const translucent = opacity < 1;
    for (const link of summary.links) {
      const group = new THREE.Group();
      group.matrixAutoUpdate = false;
      let primitives = 0;
      for (const visual of link.visuals) {
        const geometry = primitiveGeometry(visual.geometry);
        if (!geometry) continue;
        primitives += 1;
        const rgba = visual.color || null;
        const material = new THREE.MeshStandardMaterial({
          color: color || (rgba ? new THREE.Color(rgba[0], rgba[1], rgba[2]) : DEFAULT_COLOR),
          transparent: translucent || (rgba && rgba[3] < 1),
          opacity: translucent ? opacity : rgba ? rgba[3] : 1,
          depthWrite: !translucent,
          roughness: 0.6,
          metalness: 0.1,
        });
        this.materials.push(material);
        const mesh = new THREE.Mesh(geometry, material);
        mesh.matrixAutoUpdate = false;
        mesh.matrix.copy(originMatrix(visual.origin));
        group.add(mesh);
      }
      if (primitives === 0 && !translucent) {
        group.add(new THREE.AxesHelper(triadSize));
      }
      this.links.set(link.name, group);
      this.group.add(group);
    }
    // Skeleton: one segment per joint, parent frame origin → child frame origin, drawn as a
    // thin rod where the child link has no primitive visual (meshes are never loaded).
    const rodMaterial = new THREE.MeshStandardMaterial({
      color: color || '#4b5568',
      transparent: translucent,
      opacity: translucent ? Math.min(1, opacity * 1.6) : 1,
      depthWrite: !translucent,
    });
    this.materials.push(rodMaterial);
    const rodGeometry = new THREE.CylinderGeometry(1, 1, 1, 12);
    const ballGeometry = new THREE.SphereGeometry(1, 16, 12);
    this.rods = [];
    const drawn = new Set(summary.links.filter((l) => l.visuals.some((v) => v.geometry.type !== 'mesh')).map((l) => l.name));
    for (const joint of summary.joints) {
      if (drawn.has(joint.child)) continue;
      const rod = new THREE.Mesh(rodGeometry, rodMaterial);
      const ball = new THREE.Mesh(ballGeometry, rodMaterial);
      rod.scale.setScalar(triadSize * 0.25);
      ball.scale.setScalar(triadSize * 0.45);
      this.group.add(rod, ball);
      this.rods.push({ joint, rod, ball });
    }
  }

  /** Poses every link: `frames` is the `frames` list of a POST /fk answer. */
  setFrames(frames) {
    const origins = new Map();
    for (const frame of frames) {
      const group = this.links.get(frame.link);
      if (!group) continue;
      group.matrix.copy(toMatrix(frame.pose));
      group.matrixWorldNeedsUpdate = true;
      origins.set(frame.link, new THREE.Vector3().setFromMatrixPosition(group.matrix));
    }
    const up = new THREE.Vector3(0, 1, 0);
    for (const { joint, rod, ball } of this.rods) {
      const a = origins.get(joint.parent) || new THREE.Vector3();
      const b = origins.get(joint.child) || a;
      const along = new THREE.Vector3().subVectors(b, a);
      const length = along.length();
      ball.position.copy(b);
      rod.visible = length > 1e-9;
      if (!rod.visible) continue;
      rod.position.copy(a).addScaledVector(along, 0.5);
      rod.quaternion.setFromUnitVectors(up, along.divideScalar(length));
      rod.scale.y = length;
    }
    return origins;
  }

  setEmphasis(on) {
    for (const m of this.materials) {
      if (m.emissive) m.emissive.set(on ? '#333333' : '#000000');
      if (m.transparent && m.userData.baseOpacity === undefined) m.userData.baseOpacity = m.opacity;
      if (m.userData.baseOpacity !== undefined) m.opacity = on ? Math.min(1, m.userData.baseOpacity * 2.4) : m.userData.baseOpacity;
    }
  }

  dispose() {
    this.group.traverse((o) => {
      if (o.geometry) o.geometry.dispose();
    });
    for (const m of this.materials) m.dispose();
  }
}

export class Viewer {
  constructor(container) {
    this.container = container;
    this.ready = false;
    try {
      this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    } catch (e) {
      const message = document.createElement('p');
      message.className = 'no-webgl';
      message.textContent = 'The 3D view needs WebGL, which this browser does not offer. Everything else works.';
      container.replaceChildren(message);
      return;
    }
    this.ready = true;
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    container.appendChild(this.renderer.domElement);
    this.labels = new CSS2DRenderer();
    this.labels.domElement.style.position = 'absolute';
    this.labels.domElement.style.top = '0';
    this.labels.domElement.style.pointerEvents = 'none';
    container.appendChild(this.labels.domElement);

    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color('#e9edf3');
    this.camera = new THREE.PerspectiveCamera(40, 1, 0.005, 200);
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(2.2, -2.6, 1.6);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.enableDamping = true;
    this.scene.add(new THREE.HemisphereLight('#ffffff', '#8d8f96', 1.6));
    const sun = new THREE.DirectionalLight('#ffffff', 1.6);
    sun.position.set(3, -2, 5);
    this.scene.add(sun);
    this.world = new THREE.Group();
    this.scene.add(this.world);
    this.ghosts = [];
    this.frameMarkers = new Map();

    new ResizeObserver(() => this.resize()).observe(container);
    this.resize();
    // Draws only when something changed (a new pose, the camera moving or settling), so an
    // idle page costs nothing.
    this.dirty = true;
    const loop = () => {
      const moved = this.controls.update();
      if (moved || this.dirty) {
        this.dirty = false;
        this.renderer.render(this.scene, this.camera);
        this.labels.render(this.scene, this.camera);
      }
      requestAnimationFrame(loop);
    };
    loop();
  }

  /** Asks for a new drawing at the next frame. */
  redraw() {
    this.dirty = true;
  }

  resize() {
    if (!this.ready) return;
    const { clientWidth: w, clientHeight: h } = this.container;
    if (w === 0 || h === 0) return;
    this.renderer.setSize(w, h);
    this.labels.setSize(w, h);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.redraw();
  }

  /** Shows a new robot; `frames` (its first poses) set the scale and the camera. */
  setRobot(summary, frames) {
    if (!this.ready) return;
    this.clearGhosts();
    this.clearFrames();
    if (this.drawing) {
      this.world.remove(this.drawing.group);
      this.drawing.dispose();
    }
    for (const helper of this.helpers || []) this.world.remove(helper);
    const points = frames.map((f) => new THREE.Vector3(f.pose[0][3], f.pose[1][3], f.pose[2][3]));
    const box = new THREE.Box3().setFromPoints(points.length ? points : [new THREE.Vector3()]);
    const size = Math.max(0.2, box.getSize(new THREE.Vector3()).length());
    this.scale = size;
    this.summary = summary;
    this.drawing = new RobotDrawing(summary, { triadSize: size * 0.05 });
    this.world.add(this.drawing.group);
    const grid = new THREE.GridHelper(size * 3, 30, '#9aa3b2', '#c9ced8');
    grid.rotation.x = Math.PI / 2; // GridHelper lies in XZ; URDF's ground is XY
    const axes = new THREE.AxesHelper(size * 0.25);
    this.helpers = [grid, axes];
    this.world.add(grid, axes);
    const centre = box.getCenter(new THREE.Vector3());
    this.controls.target.copy(centre);
    this.camera.position.copy(centre).add(new THREE.Vector3(1.3, -1.6, 0.9).multiplyScalar(size));
    this.camera.near = size / 500;
    this.camera.far = size * 100;
    this.camera.updateProjectionMatrix();
    this.setFrames(frames);
  }

  setFrames(frames) {
    if (!this.ready || !this.drawing) return;
    this.drawing.setFrames(frames);
    this.redraw();
  }

  /** Shows (or hides) a larger axis triad on a link. */
  toggleFrame(link, on) {
    if (!this.ready || !this.drawing) return;
    const group = this.drawing.links.get(link);
    if (!group) return;
    if (on && !this.frameMarkers.has(link)) {
      const marker = new THREE.AxesHelper(this.scale * 0.15);
      marker.material.depthTest = false;
      marker.renderOrder = 10;
      const label = this.label(link, '#1d2330', 'frame-label');
      marker.add(label);
      group.add(marker);
      this.frameMarkers.set(link, marker);
    } else if (!on && this.frameMarkers.has(link)) {
      const marker = this.frameMarkers.get(link);
      marker.traverse((o) => o.element && o.element.remove());
      group.remove(marker);
      this.frameMarkers.delete(link);
    }
    this.redraw();
  }

  /** Removes every link frame marker and its label (the labels are DOM elements of their own). */
  clearFrames() {
    for (const marker of this.frameMarkers.values()) {
      marker.traverse((o) => o.element && o.element.remove());
      if (marker.parent) marker.parent.remove(marker);
    }
    this.frameMarkers.clear();
  }

  /** A text label in the scene; `text` (a link name, say) is set as text, never parsed. */
  label(text, color, className = 'ghost-label') {
    const element = document.createElement('span');
    element.className = className;
    element.textContent = text;
    element.style.background = color;
    return new CSS2DObject(element);
  }

  /** Overlays translucent arms, one per frames list, labelled at `labelLink`; `current` is highlighted. */
  setGhosts(framesList, labelLink, current) {
    if (!this.ready || !this.summary) return;
    this.clearGhosts();
    framesList.forEach((frames, i) => {
      const color = PALETTE[i % PALETTE.length];
      const drawing = new RobotDrawing(this.summary, { color, opacity: 0.25, triadSize: this.scale * 0.05 });
      const origins = drawing.setFrames(frames);
      const label = this.label(`#${i + 1}`, color);
      if (i === current) label.element.classList.add('current');
      label.position.copy(origins.get(labelLink) || new THREE.Vector3());
      drawing.group.add(label);
      drawing.setEmphasis(i === current);
      this.world.add(drawing.group);
      this.ghosts.push(drawing);
    });
    this.redraw();
  }

  highlightGhost(current) {
    this.ghosts.forEach((g, i) => {
      g.setEmphasis(i === current);
      g.group.traverse((o) => o.element && o.element.classList.toggle('current', i === current));
    });
    this.redraw();
  }

  clearGhosts() {
    for (const g of this.ghosts || []) {
      g.group.traverse((o) => o.element && o.element.remove());
      this.world.remove(g.group);
      g.dispose();
    }
    this.ghosts = [];
    this.redraw();
  }
}
