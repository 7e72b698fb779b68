// The 3D skeleton viewer of the SMooGPT page (an ES module, served by the app itself).
//
// The server sends one motion as JSON (ui/viewer.py, `viewer_payload`): joint positions
// (T, 22, 3) flattened, metres, Y up, the skeleton's parents, which body part each joint
// belongs to, the part colours and labels, foot contacts and the ground height. The page
// draws and plays it on its own: the scene is built once, each frame only moves meshes.
//
//   import { mountViewer } from ".../viewer.js";
//   const viewer = mountViewer(element);   // element holds the template of ui/viewer.py
//   viewer.setMotion(payload);
//
// Tests and `bench app` read `element.smooViewer` (this object): `frame`, `motion`,
// `previous`, `stats` (performance.now() times of the last motion's arrival and first
// moving frame) and `camera`.

import {
  BufferGeometry, CanvasTexture, CircleGeometry, Color, CylinderGeometry, DirectionalLight, DoubleSide,
  Float32BufferAttribute, Group, HemisphereLight, Line, LineBasicMaterial, Mesh, MeshBasicMaterial,
  MeshLambertMaterial, OrbitControls, PerspectiveCamera, PlaneGeometry, Quaternion, RepeatWrapping, RingGeometry,
  Scene, SphereGeometry, SRGBColorSpace, Vector3, WebGLRenderer,
} from "./vendor/three/three-bundle.min.js";

const BONE_RADIUS = 0.022;        // metres
const JOINT_RADIUS = 0.03;
const HEAD_RADIUS = 0.09;
const GHOST_OPACITY = 0.22;
const CAMERA_DISTANCE = 4.2;      // metres from the root, first view
const TARGET_HEIGHT = 0.9;        // the camera looks at this height above the ground
const FLOOR_SIZE = 30;            // metres: the checker floor, kept centred under the body
const UP = new Vector3(0, 1, 0);

// joints_b64: base64 of little-endian float32 (T, 22, 3); contacts: a "0"/"1" string per foot.
function decode(data) {
  const frames = data.frames;
  const bytes = Uint8Array.from(atob(data.joints_b64), (c) => c.charCodeAt(0));
  const joints = new Float32Array(bytes.buffer);
  const count = data.parents.length;
  if (joints.length !== frames * count * 3) throw new Error("viewer: joints do not match frames × joints × 3");
  const contacts = {};
  for (const side of ["left", "right"]) contacts[side] = Array.from(data.contacts[side], (c) => c === "1");
  return { ...data, joints, contacts, count };
}

function jointAt(motion, t, j, out) {
  const i = (t * motion.count + j) * 3;
  return out.set(motion.joints[i], motion.joints[i + 1], motion.joints[i + 2]);
}

// One drawn skeleton: a sphere per joint, a cylinder per bone, coloured by body part.
class Skeleton {
  constructor(scene, opacity) {
    this.group = new Group();
    scene.add(this.group);
    this.opacity = opacity;
    this.bones = [];
    this.joints = [];
    this.parents = null;
    this.a = new Vector3();
    this.b = new Vector3();
    this.q = new Quaternion();
  }

  build(motion) {
    const key = motion.parents.join(",") + "|" + motion.parts.map((p) => p.color).join(",");
    if (key === this.key) return;
    this.key = key;
    this.group.clear();
    this.bones = [];
    this.joints = [];
    const ghost = this.opacity < 1;
    const materials = motion.parts.map((part) => new MeshLambertMaterial({
      color: new Color(ghost ? "#8a8f99" : part.color), transparent: ghost, opacity: this.opacity,
      depthWrite: !ghost,
    }));
    const cylinder = new CylinderGeometry(1, 1, 1, 10);
    cylinder.translate(0, 0.5, 0);  // from the parent (y = 0) to the child (y = 1)
    const sphere = new SphereGeometry(1, 16, 12);
    this.parents = motion.parents;
    for (let j = 0; j < motion.count; j++) {
      const material = materials[motion.joint_part[j]];
      const ball = new Mesh(sphere, material);
      const radius = j === motion.head ? HEAD_RADIUS : JOINT_RADIUS;
      ball.scale.setScalar(radius);
      this.group.add(ball);
      this.joints.push(ball);
      if (motion.parents[j] >= 0) {
        const bone = new Mesh(cylinder, material);
        this.group.add(bone);
        this.bones.push([j, bone]);
      }
    }
  }

  pose(motion, t) {
    for (let j = 0; j < motion.count; j++) jointAt(motion, t, j, this.joints[j].position);
    for (const [j, bone] of this.bones) {
      jointAt(motion, t, this.parents[j], this.a);
      jointAt(motion, t, j, this.b);
      this.b.sub(this.a);
      const length = Math.max(this.b.length(), 1e-6);
      bone.position.copy(this.a);
      bone.quaternion.setFromUnitVectors(UP, this.b.divideScalar(length));
      bone.scale.set(BONE_RADIUS, length, BONE_RADIUS);
    }
  }
}

class Viewer {
  constructor(element) {
    this.element = element;
    this.stage = element.querySelector(".smoo-stage");
    this.controlsBar = {
      play: element.querySelector(".smoo-play"),
      scrub: element.querySelector(".smoo-scrub"),
      counter: element.querySelector(".smoo-counter"),
      speed: element.querySelector(".smoo-speed"),
      loop: element.querySelector(".smoo-loop"),
      follow: element.querySelector(".smoo-follow"),
      ghost: element.querySelector(".smoo-ghost"),
      legend: element.querySelector(".smoo-legend"),
      empty: element.querySelector(".smoo-empty"),
    };
    this.motion = null;
    this.previous = null;
    this.frame = 0;
    this.clock = 0;           // seconds into the clip
    this.playing = true;
    this.stats = { motionId: null, receivedAt: null, firstMoveAt: null, updates: 0 };

    this.renderer = new WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.outputColorSpace = SRGBColorSpace;
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.stage.appendChild(this.renderer.domElement);
    this.scene = new Scene();
    this.scene.background = new Color(element.dataset.background || "#f3f4f6");
    this.camera = new PerspectiveCamera(40, 4 / 3, 0.05, 200);
    this.camera.position.set(3, 1.8, 3);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.target.set(0, TARGET_HEIGHT, 0);
    // Draw only when something changed (a new frame, the camera, the size): the clip has 20
    // frames a second and a software-rendered WebGL canvas at 60 Hz would take the CPU the
    // server needs for the video.
    this.dirty = true;
    this.controls.addEventListener("change", () => { this.dirty = true; });
    this.scene.add(new HemisphereLight(0xffffff, 0x8a8f99, 2.2));
    const sun = new DirectionalLight(0xffffff, 1.6);
    sun.position.set(-2, 5, 3);
    this.scene.add(sun);

    this.grid = new Mesh(new PlaneGeometry(FLOOR_SIZE, FLOOR_SIZE), new MeshBasicMaterial());
    this.grid.rotation.x = -Math.PI / 2;
    this.scene.add(this.grid);
    this.floorKey = null;
    this.skeleton = new Skeleton(this.scene, 1);
    this.ghost = new Skeleton(this.scene, GHOST_OPACITY);
    this.pathLine = new Line(new BufferGeometry(), new LineBasicMaterial({ color: 0x6b8f99 }));
    this.scene.add(this.pathLine);
    this.contactMarks = new Group();    // every footfall of the clip, faint, on the ground
    this.scene.add(this.contactMarks);
    this.footRings = {};                // the feet down at the current frame, bright
    this.followed = new Vector3();

    this.bindControls();
    this.resize();
    new ResizeObserver(() => this.resize()).observe(this.stage);
    this.last = performance.now();
    this.renderer.setAnimationLoop(() => this.tick());
  }

  bindControls() {
    const c = this.controlsBar;
    c.play.addEventListener("click", () => this.setPlaying(!this.playing));
    c.scrub.addEventListener("input", () => {
      this.setPlaying(false);
      this.seek(Number(c.scrub.value));
    });
    c.ghost.addEventListener("change", () => this.drawFrame());
  }

  setPlaying(playing) {
    this.playing = playing;
    this.controlsBar.play.textContent = playing ? "❚❚ pause" : "▶ play";
    this.controlsBar.play.setAttribute("aria-pressed", String(playing));
  }

  seek(frame) {
    if (!this.motion) return;
    this.frame = Math.max(0, Math.min(this.motion.frames - 1, Math.round(frame)));
    this.clock = this.frame / this.motion.fps;
    this.drawFrame();
  }

  resize() {
    const width = Math.max(this.stage.clientWidth, 50);
    const height = Math.max(this.stage.clientHeight, 50);
    this.renderer.setSize(width, height, false);
    this.camera.aspect = width / height;
    this.camera.updateProjectionMatrix();
    this.dirty = true;
  }

  setMotion(data) {
    if (!data || !data.joints_b64) return;
    if (this.motion && data.id === this.motion.id) return;
    const motion = decode(data);
    this.previous = this.motion;
    this.motion = motion;
    this.stats = { motionId: motion.id, receivedAt: performance.now(), firstMoveAt: null,
                   updates: this.stats.updates + 1 };
    this.controlsBar.empty.hidden = true;
    this.controlsBar.ghost.disabled = !this.previous;
    this.controlsBar.scrub.max = String(motion.frames - 1);
    this.skeleton.build(motion);
    if (this.previous) this.ghost.build(this.previous);
    this.grid.position.y = motion.ground;
    this.paintFloor(motion.floor);
    this.buildPath(motion);
    this.buildContacts(motion);
    this.buildLegend(motion);
    this.frameCamera(motion, !this.previous);
    this.frame = 0;
    this.clock = 0;
    this.setPlaying(true);
    this.drawFrame();
  }

  buildPath(motion) {
    const points = [];
    for (let t = 0; t < motion.frames; t++) {
      const i = t * motion.count * 3;
      points.push(motion.joints[i], motion.ground + 0.003, motion.joints[i + 2]);
    }
    this.pathLine.geometry.dispose();
    this.pathLine.geometry = new BufferGeometry();
    this.pathLine.geometry.setAttribute("position", new Float32BufferAttribute(points, 3));
  }

  buildContacts(motion) {
    this.contactMarks.clear();
    const disc = new CircleGeometry(0.035, 16);
    disc.rotateX(-Math.PI / 2);
    const ring = new RingGeometry(0.06, 0.085, 24);
    ring.rotateX(-Math.PI / 2);
    const p = new Vector3();
    for (const side of ["left", "right"]) {
      const color = new Color(motion.contact_colors[side]);
      const faint = new MeshBasicMaterial({ color, transparent: true, opacity: 0.35, side: DoubleSide });
      const contact = motion.contacts[side];
      for (let t = 0; t < motion.frames; t++) {
        if (!contact[t] || (t > 0 && contact[t - 1])) continue;   // one mark where each footfall begins
        const mark = new Mesh(disc, faint);
        jointAt(motion, t, motion.feet[side], p);
        mark.position.set(p.x, motion.ground + 0.002, p.z);
        this.contactMarks.add(mark);
      }
      if (!this.footRings[side]) {
        this.footRings[side] = new Mesh(ring, new MeshBasicMaterial({ color, side: DoubleSide }));
        this.scene.add(this.footRings[side]);
      }
      this.footRings[side].material.color = color;
    }
  }

  buildLegend(motion) {
    const legend = this.controlsBar.legend;
    legend.replaceChildren();
    for (const part of motion.parts) {
      const item = document.createElement("span");
      item.className = "smoo-legend-item";
      item.dataset.part = part.name;
      const swatch = document.createElement("i");
      swatch.style.background = part.color;
      item.append(swatch, part.label);
      legend.append(item);
    }
    const feet = document.createElement("span");
    feet.className = "smoo-legend-item";
    feet.textContent = "◯ foot on the ground · line: root path";
    legend.append(feet);
  }

  // Looks at the motion from in front and to the side of where the body first faces.
  frameCamera(motion, fromFront) {
    const root = jointAt(motion, 0, 0, new Vector3());
    const target = new Vector3(root.x, motion.ground + TARGET_HEIGHT, root.z);
    if (fromFront) {
      const across = jointAt(motion, 0, motion.hips.left, new Vector3()).sub(jointAt(motion, 0, motion.hips.right,
                                                                                        new Vector3()));
      const forward = across.cross(UP).setY(0);
      if (forward.lengthSq() < 1e-8) forward.set(0, 0, 1);
      forward.normalize().applyAxisAngle(UP, Math.PI / 5);
      this.camera.position.copy(target).addScaledVector(forward, CAMERA_DISTANCE).add(new Vector3(0, 0.8, 0));
    } else {
      this.camera.position.add(target.clone().sub(this.controls.target));  // keep the user's angle and zoom
    }
    this.controls.target.copy(target);
    this.controls.update();
    this.followed.set(root.x, 0, root.z);
    this.placeGrid();
  }

  follow(motion, t) {
    if (!this.controlsBar.follow.checked) return;
    const i = t * motion.count * 3;
    const delta = new Vector3(motion.joints[i] - this.followed.x, 0, motion.joints[i + 2] - this.followed.z);
    this.followed.x += delta.x;
    this.followed.z += delta.z;
    this.camera.position.add(delta);
    this.controls.target.add(delta);
    this.placeGrid();
  }

  // The floor is finite: keep it centred under the body, moved by whole tile pairs so the checker stays put.
  placeGrid() {
    const step = 2 * this.tile;
    this.grid.position.x = Math.round(this.followed.x / step) * step;
    this.grid.position.z = Math.round(this.followed.z / step) * step;
  }

  // The video's checker floor (the same tile size and colours), as a repeated 2×2-tile texture.
  paintFloor(floor) {
    const key = [floor.light, floor.dark, floor.tile].join();
    if (key === this.floorKey) return;
    this.floorKey = key;
    this.tile = floor.tile;
    const canvas = document.createElement("canvas");
    canvas.width = canvas.height = 64;
    const ctx = canvas.getContext("2d");
    ctx.fillStyle = floor.light;
    ctx.fillRect(0, 0, 64, 64);
    ctx.fillStyle = floor.dark;
    ctx.fillRect(0, 0, 32, 32);
    ctx.fillRect(32, 32, 32, 32);
    const texture = new CanvasTexture(canvas);
    texture.colorSpace = SRGBColorSpace;
    texture.wrapS = texture.wrapT = RepeatWrapping;
    texture.repeat.set(FLOOR_SIZE / (2 * floor.tile), FLOOR_SIZE / (2 * floor.tile));
    texture.anisotropy = this.renderer.capabilities.getMaxAnisotropy();
    this.grid.material.map = texture;
    this.grid.material.needsUpdate = true;
  }

  drawFrame() {
    const motion = this.motion;
    if (!motion) return;
    const t = this.frame;
    this.skeleton.pose(motion, t);
    const ghostOn = this.controlsBar.ghost.checked && this.previous;
    this.ghost.group.visible = Boolean(ghostOn);
    if (ghostOn) this.ghost.pose(this.previous, Math.min(t, this.previous.frames - 1));
    const p = new Vector3();
    for (const side of ["left", "right"]) {
      const ring = this.footRings[side];
      ring.visible = Boolean(motion.contacts[side][t]);
      jointAt(motion, t, motion.feet[side], p);
      ring.position.set(p.x, motion.ground + 0.004, p.z);
    }
    this.pathLine.geometry.setDrawRange(0, t + 1);
    this.follow(motion, t);
    this.controlsBar.scrub.value = String(t);
    this.controlsBar.counter.textContent =
      `frame ${t + 1} / ${motion.frames} · ${(t / motion.fps).toFixed(2)} s`;
    this.element.dataset.frame = String(t);
    this.element.dataset.motionId = String(motion.id);
    this.dirty = true;
    if (t > 0 && this.stats.firstMoveAt === null) this.stats.firstMoveAt = performance.now();
  }

  tick() {
    const now = performance.now();
    const dt = Math.min((now - this.last) / 1000, 0.25);
    this.last = now;
    const motion = this.motion;
    if (motion && this.playing) {
      this.clock += dt * Number(this.controlsBar.speed.value || 1);
      let frame = Math.floor(this.clock * motion.fps);
      if (frame >= motion.frames) {
        if (this.controlsBar.loop.checked) {
          this.clock %= motion.frames / motion.fps;
          frame = Math.floor(this.clock * motion.fps);
        } else {
          frame = motion.frames - 1;
          this.setPlaying(false);
        }
      }
      if (frame !== this.frame) {
        this.frame = frame;
        this.drawFrame();
      }
    }
    if (!this.dirty) return;
    this.dirty = false;
    this.renderer.render(this.scene, this.camera);
  }
}

export function mountViewer(element) {
  if (!element.smooViewer) element.smooViewer = new Viewer(element);
  return element.smooViewer;
}
