// bikesim's first-person view: one browser window is one screen of the participant's view.
//
// It subscribes to the scene stream at ws://<this host>/scene (docs/scene-protocol.md), builds
// the street from the trial's `world` message and draws every `frame` from the participant's
// eye. After each drawn frame it reports `drawn`, with the time on the server's clock (an
// NTP-style handshake maps this page's clock to it), so the loop can log the latency from the
// tick to the screen.
//
// World coordinates are SUMO's and are used as they come: x east, y north, z up (metres),
// headings in radians counter-clockwise from +x, lean positive to the rider's right.

import * as THREE from "three";
import { OrbitControls } from "three/addons/OrbitControls.js";

const PROTOCOL = "bikesim.scene";
const VERSION = 1;
// Clock handshake: probes at connect, then one every few seconds; the offset comes from the
// probe with the shortest round trip among the most recent ones (a window, so that the
// offset follows a drift between two machines' clocks).
const CLOCK_PROBES_AT_CONNECT = 8;
const CLOCK_PROBE_PERIOD_MS = 5000;
const CLOCK_PROBE_WINDOW = 16;
// How far the newest frame's motion may be carried forward when no newer frame has come [s].
const DEFAULT_MAX_EXTRAPOLATION_S = 0.05;
const RECONNECT_MS = 1000;

// Unlit surfaces show exactly these sRGB colours; tests read them through state().palette.
const PALETTE = {
  sky: [150, 196, 234],
  grass: [88, 132, 62],
  road: [88, 88, 92],
  pavement: [168, 166, 160],
  marking: [236, 236, 232],
  crossing: [110, 108, 104],
};
const KERB_COLOUR = [196, 194, 188];
const TRUNK_COLOUR = [96, 70, 44];
const CROWN_COLOUR = [52, 96, 44];
const POST_COLOUR = [70, 72, 76];
const WHEEL_COLOUR = [22, 22, 22];
const FRONT_LIGHT_COLOUR = [255, 255, 240];
const REAR_LIGHT_COLOUR = [200, 0, 0];
const UNKNOWN_VEHICLE_COLOUR = [128, 128, 128];

// Sizes of the things the world message leaves to the renderer [m].
const KERB_STONE_WIDTH = 0.15;
const MITER_LIMIT = 4; // a border at a bend moves along the bisector at most this many widths
const GROUND_DEPTH = 0.03; // the grass lies this far below the road, so they never fight
const MAX_TRIANGLE_LENGTH = 4; // surfaces are cut into pieces no longer than this
const GROUND_FINE_CELLS = 5; // the ground's cells of 8 × MAX_TRIANGLE_LENGTH each side of its centre
const TREE_SPACING = [9, 22]; // along a kerb, between one tree and the next
const TREE_SETBACK = [1.0, 7.0]; // beyond the pavement's outer edge
const TREE_HEIGHT = [4.5, 8.0];
const POST_SPACING = 30;
const POST_HEIGHT = 4.0;
const PATH_CLEARANCE = 2.0; // kept free beside the rider's path, beyond its half-width
const PATH_CUT_CLEARANCE = 0.05; // no surface is cut nearer than this to the rider's path line

function srgb([r, g, b]) {
  return new THREE.Color().setRGB(r / 255, g / 255, b / 255, THREE.SRGBColorSpace);
}

function unlit(colour, extra = {}) {
  return new THREE.MeshBasicMaterial({ color: srgb(colour), side: THREE.DoubleSide, ...extra });
}

// Lying surfaces drawn over one another (grass, lanes, crossing, markings) are ordered by
// the depth test's polygon offset instead of a visible height.
function decal(colour, layer) {
  return unlit(colour, { polygonOffset: true, polygonOffsetFactor: -layer, polygonOffsetUnits: -4 * layer });
}

// ---------------------------------------------------------------------------------------
// Geometry helpers (plane geometry in x, y; z given).

function offsetPolyline(points, distance) {
  // The polyline `distance` to the left of `points` (negative: to the right), mitred.
  const dirs = [];
  for (let i = 0; i + 1 < points.length; i++) {
    const dx = points[i + 1][0] - points[i][0];
    const dy = points[i + 1][1] - points[i][1];
    const n = Math.hypot(dx, dy) || 1;
    dirs.push([dx / n, dy / n]);
  }
  const out = [];
  const last = points.length - 1;
  for (let i = 0; i <= last; i++) {
    let nx, ny, scale = 1;
    if (i === 0 || i === last) {
      const [ux, uy] = dirs[i === 0 ? 0 : dirs.length - 1];
      nx = -uy; ny = ux;
    } else {
      const [ax, ay] = dirs[i - 1];
      const [bx, by] = dirs[i];
      const mx = ax + bx, my = ay + by;
      const norm = Math.hypot(mx, my);
      if (norm < 1e-9) {
        nx = -ay; ny = ax;
      } else {
        nx = -my / norm; ny = mx / norm;
        const cosHalf = nx * -ay + ny * ax;
        scale = 1 / Math.max(cosHalf, 1 / MITER_LIMIT);
      }
    }
    out.push([points[i][0] + distance * scale * nx, points[i][1] + distance * scale * ny]);
  }
  return out;
}

function cleanPolyline(points) {
  const kept = [];
  for (const p of points) {
    const q = kept[kept.length - 1];
    if (!q || Math.hypot(p[0] - q[0], p[1] - q[1]) > 1e-9) kept.push(p);
  }
  return kept;
}

function lerp3(p, q, f) {
  return [p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1]), p[2] + f * (q[2] - p[2])];
}

// Triangles between two polylines of the same length, each point [x, y, z], cut into pieces
// at most MAX_TRIANGLE_LENGTH long. A long triangle passing beside the eye has a corner
// nearly level with it and far to the side, where a software rasteriser loses it. It also
// loses triangles with a corner within a few millimetres of the plane through the eye
// parallel to the screen: a fixed side screen's plane holds the rider's path when they ride
// straight along it, so the cuts are kept `PATH_CUT_CLEARANCE` off that line (`nearPath`).
function addStrip(positions, a, b, nearPath = () => false) {
  for (let i = 0; i + 1 < a.length; i++) {
    const length = Math.max(Math.hypot(a[i + 1][0] - a[i][0], a[i + 1][1] - a[i][1], a[i + 1][2] - a[i][2]),
                            Math.hypot(b[i + 1][0] - b[i][0], b[i + 1][1] - b[i][1], b[i + 1][2] - b[i][2]));
    const pieces = Math.max(1, Math.ceil(length / MAX_TRIANGLE_LENGTH));
    const cuts = [0];
    for (let k = 1; k < pieces; k++) {
      let f = k / pieces;
      if (nearPath(lerp3(a[i], a[i + 1], f)) || nearPath(lerp3(b[i], b[i + 1], f))) {
        f += (2 * PATH_CUT_CLEARANCE) / (length || 1);
      }
      cuts.push(f);
    }
    cuts.push(1);
    for (let k = 0; k + 1 < cuts.length; k++) {
      const a0 = lerp3(a[i], a[i + 1], cuts[k]), a1 = lerp3(a[i], a[i + 1], cuts[k + 1]);
      const b0 = lerp3(b[i], b[i + 1], cuts[k]), b1 = lerp3(b[i], b[i + 1], cuts[k + 1]);
      positions.push(...a0, ...b0, ...a1);
      positions.push(...a1, ...b0, ...b1);
    }
  }
}

function at(points, z) {
  return points.map(([x, y]) => [x, y, z]);
}

function meshOf(positions, material) {
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute("position", new THREE.Float32BufferAttribute(positions, 3));
  geometry.computeVertexNormals();
  return new THREE.Mesh(geometry, material);
}

function distanceToPolyline(p, points) {
  let best = Infinity;
  for (let i = 0; i + 1 < points.length; i++) {
    const [ax, ay] = points[i];
    const [bx, by] = points[i + 1];
    const dx = bx - ax, dy = by - ay;
    const len2 = dx * dx + dy * dy;
    const s = len2 > 0 ? Math.min(1, Math.max(0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / len2)) : 0;
    best = Math.min(best, Math.hypot(p[0] - ax - s * dx, p[1] - ay - s * dy));
  }
  return best;
}

// The ground grid's lines along one axis, from its centre [m]: cells of `cell` out to
// GROUND_FINE_CELLS of them each side, where the rider rides and every triangle must be
// small, then each cell twice the one before, out past `reach`. A software rasteriser's
// cost is in its triangles, and a uniform grid to the far plane makes tens of thousands;
// the lines are shared by whole rows and columns, so no edge ends on another's middle.
function groundOffsets(cell, reach) {
  const side = [];
  let at = 0;
  for (let k = 1; k <= GROUND_FINE_CELLS; k++) side.push((at = k * cell));
  for (let size = 2 * cell; at < reach; size *= 2) side.push((at += size));
  return [...side.map((d) => -d).reverse(), 0, ...side];
}

// Mulberry32: a small seeded generator, so the same seed gives the same roadside everywhere.
function seededRandom(seed) {
  let a = Number(BigInt.asUintN(32, BigInt(seed)));
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

// ---------------------------------------------------------------------------------------
// The static street, from a world message.

// Whether a point [x, y, …] lies within `clearance` [m] of the (infinite) line of the rider's
// path across the road, the crossing's start and heading.
function nearLine(crossing, clearance) {
  if (!crossing) return () => false;
  const ux = Math.cos(crossing.heading), uy = Math.sin(crossing.heading);
  const [sx, sy] = crossing.start;
  return (p) => Math.abs(-(p[0] - sx) * uy + (p[1] - sy) * ux) < clearance;
}

class Street {
  constructor(world) {
    this.group = new THREE.Group();
    this.lanes = world.lanes.map((lane) => ({ ...lane, centreline: cleanPolyline(lane.centreline) }));
    this.roadside = { trees: 0, posts: 0 };
    this.nearPath = nearLine(world.crossing, PATH_CUT_CLEARANCE);
    this.addGround(world);
    this.addLanes();
    this.addCrossing(world.crossing);
    this.addMarkings(world.markings || []);
    this.addKerbsAndPavement(world.kerbs || [], world.pavement_width || 0, world);
  }

  onRoad(p, margin) {
    return this.lanes.some((lane) => distanceToPolyline(p, lane.centreline) < lane.width / 2 + margin);
  }

  addGround(world) {
    const xs = [], ys = [];
    for (const lane of this.lanes) for (const [x, y] of lane.centreline) { xs.push(x); ys.push(y); }
    const far = (world.display && world.display.far) || 1000;
    const cx = xs.length ? (Math.min(...xs) + Math.max(...xs)) / 2 : 0;
    const cy = ys.length ? (Math.min(...ys) + Math.max(...ys)) / 2 : 0;
    const reach = (xs.length ? Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys)) : 0) / 2 + far;
    const cell = 8 * MAX_TRIANGLE_LENGTH;
    // The grid's lines are whole cells from its centre; with the centre half a cell off the
    // start of the rider's path, none runs along an axis-aligned path (see addStrip).
    let gx = cx, gy = cy;
    if (world.crossing) {
      const [sx, sy] = world.crossing.start;
      gx = sx + cell / 2 + cell * Math.round((cx - sx) / cell);
      gy = sy + cell / 2 + cell * Math.round((cy - sy) / cell);
    }
    const offsets = groundOffsets(cell, reach + Math.hypot(gx - cx, gy - cy));
    const positions = [], index = [];
    for (const dy of offsets) for (const dx of offsets) positions.push(gx + dx, gy + dy, -GROUND_DEPTH);
    const n = offsets.length;
    for (let j = 0; j + 1 < n; j++) {
      for (let i = 0; i + 1 < n; i++) {
        const a = j * n + i, b = a + 1, c = a + n, d = c + 1;
        index.push(a, b, d, a, d, c);
      }
    }
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute("position", new THREE.Float32BufferAttribute(positions, 3));
    geometry.setIndex(index);
    this.group.add(new THREE.Mesh(geometry, unlit(PALETTE.grass)));
  }

  addLanes() {
    const positions = [];
    for (const lane of this.lanes) {
      let left = lane.left, right = lane.right;
      if (!left || !right || left.length !== right.length || left.length < 2) {
        left = offsetPolyline(lane.centreline, lane.width / 2);
        right = offsetPolyline(lane.centreline, -lane.width / 2);
      }
      addStrip(positions, at(left, 0), at(right, 0), this.nearPath);
    }
    if (positions.length) this.group.add(meshOf(positions, decal(PALETTE.road, 1)));
  }

  addCrossing(crossing) {
    if (!crossing) return;
    const { start, heading, length, width } = crossing;
    const ux = Math.cos(heading), uy = Math.sin(heading);
    const line = [start, [start[0] + length * ux, start[1] + length * uy]];
    const positions = [];
    addStrip(positions, at(offsetPolyline(line, width / 2), 0), at(offsetPolyline(line, -width / 2), 0), this.nearPath);
    this.group.add(meshOf(positions, decal(PALETTE.crossing, 2)));
    this.crossingLine = { start, ux, uy, halfWidth: width / 2 };
  }

  besideRiderPath(p, margin) {
    const c = this.crossingLine;
    if (!c) return false;
    // Distance from the (infinite) line of the rider's path: the approach and the crossing.
    const lateral = Math.abs(-(p[0] - c.start[0]) * c.uy + (p[1] - c.start[1]) * c.ux);
    return lateral < c.halfWidth + PATH_CLEARANCE + margin;
  }

  addMarkings(markings) {
    const positions = [];
    for (const marking of markings) {
      const half = (marking.width || 0.12) / 2;
      const pieces = [];
      if (marking.style === "dashed") {
        for (let i = 0; i + 1 < marking.points.length; i += 2) pieces.push([marking.points[i], marking.points[i + 1]]);
      } else {
        pieces.push(cleanPolyline(marking.points));
      }
      for (const piece of pieces) {
        if (piece.length < 2) continue;
        addStrip(positions, at(offsetPolyline(piece, half), 0), at(offsetPolyline(piece, -half), 0), this.nearPath);
      }
    }
    if (positions.length) this.group.add(meshOf(positions, decal(PALETTE.marking, 3)));
  }

  addKerbsAndPavement(kerbs, pavementWidth, world) {
    const kerbTops = [], kerbFaces = [], pavements = [];
    const random = seededRandom(world.roadside_seed || 0);
    const trees = [], posts = [];
    for (const kerb of kerbs) {
      const points = cleanPolyline(kerb.points);
      if (points.length < 2) continue;
      const h = kerb.height || 0;
      const side = this.outwardSide(points);
      const edge = at(points, 0);
      const stoneOuter = offsetPolyline(points, side * KERB_STONE_WIDTH);
      addStrip(kerbFaces, edge, at(points, h), this.nearPath);
      addStrip(kerbTops, at(points, h), at(stoneOuter, h), this.nearPath);
      if (pavementWidth > KERB_STONE_WIDTH) {
        const outer = offsetPolyline(points, side * pavementWidth);
        addStrip(pavements, at(stoneOuter, h), at(outer, h), this.nearPath);
        addStrip(pavements, at(outer, h), at(outer, -GROUND_DEPTH), this.nearPath);
      }
      this.placeRoadside(points, side, pavementWidth, random, trees, posts);
    }
    const kerbMaterial = new THREE.MeshLambertMaterial({ color: srgb(KERB_COLOUR), side: THREE.DoubleSide });
    if (kerbTops.length) this.group.add(meshOf(kerbTops, kerbMaterial), meshOf(kerbFaces, kerbMaterial));
    if (pavements.length) this.group.add(meshOf(pavements, unlit(PALETTE.pavement)));
    this.addTrees(trees);
    this.addPosts(posts);
  }

  outwardSide(points) {
    // +1 when the pavement lies to the left of the kerb's direction, −1 to the right: the side
    // where a point just off the kerb is on no lane.
    const i = Math.floor((points.length - 1) / 2);
    const mid = [(points[i][0] + points[i + 1][0]) / 2, (points[i][1] + points[i + 1][1]) / 2];
    const [left] = offsetPolyline([points[i], points[i + 1]], 0.5);
    const probe = [left[0] + mid[0] - points[i][0], left[1] + mid[1] - points[i][1]];
    return this.onRoad(probe, -0.25) ? -1 : 1;
  }

  placeRoadside(points, side, pavementWidth, random, trees, posts) {
    const between = (range) => range[0] + random() * (range[1] - range[0]);
    const segments = [];
    let total = 0;
    for (let i = 0; i + 1 < points.length; i++) {
      const len = Math.hypot(points[i + 1][0] - points[i][0], points[i + 1][1] - points[i][1]);
      segments.push({ a: points[i], b: points[i + 1], from: total, len });
      total += len;
    }
    const pointAt = (s, offset) => {
      const seg = segments.find((g) => s <= g.from + g.len) || segments[segments.length - 1];
      const f = seg.len > 0 ? (s - seg.from) / seg.len : 0;
      const ux = (seg.b[0] - seg.a[0]) / (seg.len || 1), uy = (seg.b[1] - seg.a[1]) / (seg.len || 1);
      return [seg.a[0] + f * (seg.b[0] - seg.a[0]) - side * offset * uy,
              seg.a[1] + f * (seg.b[1] - seg.a[1]) + side * offset * ux];
    };
    for (let s = between([0, TREE_SPACING[1]]); s < total; s += between(TREE_SPACING)) {
      const height = between(TREE_HEIGHT);
      const crown = 0.22 * height;
      const p = pointAt(s, pavementWidth + crown + between(TREE_SETBACK));
      if (!this.onRoad(p, crown + 0.5) && !this.besideRiderPath(p, crown)) trees.push({ p, height, crown });
    }
    for (let s = POST_SPACING / 2; s < total; s += POST_SPACING) {
      const p = pointAt(s, Math.max(KERB_STONE_WIDTH + 0.3, pavementWidth - 0.4));
      if (!this.onRoad(p, 0.3) && !this.besideRiderPath(p, 0.2)) posts.push(p);
    }
  }

  addTrees(trees) {
    this.roadside.trees = trees.length;
    if (!trees.length) return;
    const trunkGeometry = new THREE.CylinderGeometry(0.12, 0.18, 1, 8).rotateX(Math.PI / 2).translate(0, 0, 0.5);
    const crownGeometry = new THREE.IcosahedronGeometry(1, 1);
    const trunks = new THREE.InstancedMesh(trunkGeometry, new THREE.MeshLambertMaterial({ color: srgb(TRUNK_COLOUR) }), trees.length);
    const crowns = new THREE.InstancedMesh(crownGeometry, new THREE.MeshLambertMaterial({ color: srgb(CROWN_COLOUR), flatShading: true }), trees.length);
    const m = new THREE.Matrix4();
    trees.forEach(({ p, height, crown }, i) => {
      const trunkHeight = height - crown;
      trunks.setMatrixAt(i, m.makeScale(1, 1, trunkHeight).setPosition(p[0], p[1], 0));
      crowns.setMatrixAt(i, m.makeScale(crown, crown, crown * 1.2).setPosition(p[0], p[1], trunkHeight + 0.6 * crown));
    });
    this.group.add(trunks, crowns);
  }

  addPosts(posts) {
    this.roadside.posts = posts.length;
    if (!posts.length) return;
    const geometry = new THREE.CylinderGeometry(0.05, 0.07, POST_HEIGHT, 6).rotateX(Math.PI / 2).translate(0, 0, POST_HEIGHT / 2);
    const mesh = new THREE.InstancedMesh(geometry, new THREE.MeshLambertMaterial({ color: srgb(POST_COLOUR) }), posts.length);
    const m = new THREE.Matrix4();
    posts.forEach((p, i) => mesh.setMatrixAt(i, m.makeTranslation(p[0], p[1], 0)));
    this.group.add(mesh);
  }

  dispose() {
    this.group.traverse((o) => {
      if (o.geometry) o.geometry.dispose();
      if (o.material) o.material.dispose();
    });
  }
}

// ---------------------------------------------------------------------------------------
// Vehicles: a body in the type's exact colour, dark wheels, white front and red rear lights.

const unitBox = new THREE.BoxGeometry(1, 1, 1);
const unitWheel = new THREE.CylinderGeometry(1, 1, 1, 16); // axis along y, as an axle
const unitLight = new THREE.PlaneGeometry(1, 1).rotateY(Math.PI / 2); // faces +x
const wheelMaterial = unlit(WHEEL_COLOUR);
const frontLightMaterial = unlit(FRONT_LIGHT_COLOUR);
const rearLightMaterial = unlit(REAR_LIGHT_COLOUR);

class Vehicles {
  constructor(scene) {
    this.scene = scene;
    this.byId = new Map();
    this.bodyMaterials = new Map();
    this.types = {};
  }

  setTypes(types) {
    for (const material of this.bodyMaterials.values()) material.dispose();
    this.bodyMaterials.clear();
    this.types = types || {};
    this.clear();
  }

  bodyMaterial(type) {
    if (!this.bodyMaterials.has(type)) {
      const colour = (this.types[type] && this.types[type].colour) || UNKNOWN_VEHICLE_COLOUR;
      this.bodyMaterials.set(type, new THREE.MeshBasicMaterial({ color: srgb(colour) }));
    }
    return this.bodyMaterials.get(type);
  }

  model(type, length, width) {
    const height = (this.types[type] && this.types[type].height) || 1.5;
    const group = new THREE.Group();
    // The body spans from the wheels' centres up to the type's height.
    const wheelRadius = Math.min(0.45, Math.max(0.25, 0.2 * height));
    const body = new THREE.Mesh(unitBox, this.bodyMaterial(type));
    body.scale.set(length, width, height - wheelRadius);
    body.position.z = wheelRadius + (height - wheelRadius) / 2;
    group.add(body);
    const axle = Math.max(0, length / 2 - 1.6 * wheelRadius);
    for (const x of [-axle, axle]) {
      for (const y of [-1, 1]) {
        const wheel = new THREE.Mesh(unitWheel, wheelMaterial);
        wheel.scale.set(wheelRadius, 0.25, wheelRadius);
        wheel.position.set(x, y * (width / 2 - 0.1), wheelRadius);
        group.add(wheel);
      }
    }
    const lightZ = wheelRadius + 0.35 * (height - wheelRadius);
    for (const y of [-1, 1]) {
      for (const [x, material] of [[length / 2 + 0.01, frontLightMaterial], [-length / 2 - 0.01, rearLightMaterial]]) {
        const light = new THREE.Mesh(unitLight, material);
        light.scale.set(1, Math.min(0.3, width / 6), 0.15);
        light.position.set(x, y * (width / 2 - Math.min(0.3, width / 6)), lightZ);
        group.add(light);
      }
    }
    group.userData = { type, length, width };
    return group;
  }

  // rows: [[id, type, x, y, z, heading, speed, length, width], ...] at their drawn poses.
  show(rows) {
    const seen = new Set();
    for (const [id, type, x, y, z, heading, , length, width] of rows) {
      seen.add(id);
      let group = this.byId.get(id);
      if (group && (group.userData.type !== type || group.userData.length !== length || group.userData.width !== width)) {
        this.scene.remove(group);
        group = undefined;
      }
      if (!group) {
        group = this.model(type, length, width);
        this.byId.set(id, group);
        this.scene.add(group);
      }
      group.position.set(x, y, z);
      group.rotation.set(0, 0, heading);
    }
    for (const [id, group] of this.byId) {
      if (!seen.has(id)) {
        this.scene.remove(group);
        this.byId.delete(id);
      }
    }
  }

  clear() {
    this.show([]);
  }
}

// ---------------------------------------------------------------------------------------
// Sound: each vehicle in view carries an engine and a tyre sound, synthesised (no audio
// files), placed in 3-D by a PositionalAudio on its model, heard by a listener on the camera.

const SPEED_OF_SOUND = 343; // m/s, in air at 20 °C
// Per type: the engine's firing frequency at rest [Hz], how much it rises per m/s, and the
// source's level (assumed, to sound plausible; not measured).
const ENGINE = {
  car: { idleHz: 36, hzPerMps: 2.2, level: 0.5 },
  van: { idleHz: 30, hzPerMps: 1.8, level: 0.65 },
  truck: { idleHz: 22, hzPerMps: 1.2, level: 0.9 },
  bus: { idleHz: 20, hzPerMps: 1.1, level: 0.9 },
  motorcycle: { idleHz: 55, hzPerMps: 4.0, level: 0.7 },
};
const DEFAULT_ENGINE = ENGINE.car;
const TYRE_SPEED_FOR_FULL_LEVEL = 20; // m/s: the tyre noise's gain is speed / this, at most 1
const REF_DISTANCE = 5; // m: the distance model's reference (full level up to it)
const ROLLOFF = 1; // the inverse distance model's rolloff factor
const NOISE_SECONDS = 2; // the looped white-noise buffer the tyre sound is filtered from

class Sounds {
  constructor(camera) {
    this.camera = camera;
    this.listener = null;
    this.noise = null;
    this.byId = new Map(); // id → {audio, engine, tyre, tyreGain, type, group}
  }

  context() {
    return this.listener ? this.listener.context : null;
  }

  ensureListener() {
    if (this.listener) return;
    this.listener = new THREE.AudioListener();
    this.camera.add(this.listener);
    const context = this.listener.context;
    this.noise = context.createBuffer(1, NOISE_SECONDS * context.sampleRate, context.sampleRate);
    const samples = this.noise.getChannelData(0);
    for (let i = 0; i < samples.length; i++) samples[i] = 2 * Math.random() - 1;
  }

  create(type, group) {
    const context = this.listener.context;
    const kind = ENGINE[type] || DEFAULT_ENGINE;
    const engine = context.createOscillator();
    engine.type = "sawtooth";
    const engineFilter = context.createBiquadFilter();
    engineFilter.type = "lowpass";
    engineFilter.frequency.value = 400;
    const tyre = context.createBufferSource();
    tyre.buffer = this.noise;
    tyre.loop = true;
    const tyreFilter = context.createBiquadFilter();
    tyreFilter.type = "bandpass";
    tyreFilter.frequency.value = 900;
    tyreFilter.Q.value = 0.8;
    const tyreGain = context.createGain();
    const mix = context.createGain();
    engine.connect(engineFilter).connect(mix);
    tyre.connect(tyreFilter).connect(tyreGain).connect(mix);
    const audio = new THREE.PositionalAudio(this.listener);
    audio.setNodeSource(mix);
    audio.setDistanceModel("inverse");
    audio.setRefDistance(REF_DISTANCE);
    audio.setRolloffFactor(ROLLOFF);
    audio.setVolume(kind.level);
    engine.start();
    tyre.start();
    group.add(audio);
    return { audio, engine, tyre, tyreGain, type, group, kind };
  }

  clear() {
    for (const id of [...this.byId.keys()]) this.remove(id);
  }

  remove(id) {
    const sound = this.byId.get(id);
    if (!sound) return;
    sound.engine.stop();
    sound.tyre.stop();
    sound.audio.disconnect();
    sound.group.remove(sound.audio);
    this.byId.delete(id);
  }

  // rows: the vehicles as drawn; audible(type): whether the type sounds; inView(row): whether
  // the vehicle is inside the view; eye, eyeVelocity: the listener's position and velocity.
  update(rows, audible, inView, eye, eyeVelocity) {
    const wanted = new Set();
    for (const row of rows) {
      const [id, type, x, y, , heading, speed] = row;
      const group = vehicles.byId.get(id);
      if (!group || !audible(type) || !inView(row)) continue;
      this.ensureListener();
      wanted.add(id);
      let sound = this.byId.get(id);
      if (sound && (sound.type !== type || sound.group !== group)) {
        this.remove(id);
        sound = undefined;
      }
      if (!sound) {
        sound = this.create(type, group);
        this.byId.set(id, sound);
      }
      // Doppler, the moving-source formula on the speed along the line from the eye: a
      // source closing at v is heard at f·c / (c − v).
      const dx = x - eye[0], dy = y - eye[1];
      const distance = Math.hypot(dx, dy) || 1;
      const relative = [speed * Math.cos(heading) - eyeVelocity[0], speed * Math.sin(heading) - eyeVelocity[1]];
      const closing = -(relative[0] * dx + relative[1] * dy) / distance;
      const doppler = SPEED_OF_SOUND / (SPEED_OF_SOUND - Math.min(closing, 0.5 * SPEED_OF_SOUND));
      const now = sound.audio.context.currentTime;
      sound.doppler = doppler;
      sound.engineHz = (sound.kind.idleHz + sound.kind.hzPerMps * speed) * doppler;
      sound.engine.frequency.setTargetAtTime(sound.engineHz, now, 0.05);
      sound.tyre.playbackRate.setTargetAtTime(doppler, now, 0.05);
      sound.tyreGain.gain.setTargetAtTime(Math.min(1, speed / TYRE_SPEED_FOR_FULL_LEVEL), now, 0.05);
    }
    for (const id of [...this.byId.keys()]) if (!wanted.has(id)) this.remove(id);
  }
}

// ---------------------------------------------------------------------------------------
// Motion: the newest frame, carried forward along the motion since the frame before it.

function wrapAngle(a) {
  return Math.atan2(Math.sin(a), Math.cos(a));
}

function extrapolate(newest, previous, dt) {
  // The pose `dt` seconds after `newest`; vehicles move at their own speed and heading.
  const eye = newest.eye.slice();
  const rider = newest.rider.slice();
  if (previous && newest.t > previous.t && dt > 0) {
    const span = newest.t - previous.t;
    for (let i = 0; i < 3; i++) eye[i] += ((newest.eye[i] - previous.eye[i]) / span) * dt;
    rider[3] += (wrapAngle(newest.rider[3] - previous.rider[3]) / span) * dt;
    rider[4] += ((newest.rider[4] - previous.rider[4]) / span) * dt;
  }
  const vehicles = newest.vehicles.map((row) => {
    const [id, type, x, y, z, heading, speed, length, width] = row;
    const d = dt > 0 ? speed * dt : 0;
    return [id, type, x + d * Math.cos(heading), y + d * Math.sin(heading), z, heading, speed, length, width];
  });
  return { eye, heading: rider[3], lean: rider[4], vehicles };
}

// ---------------------------------------------------------------------------------------
// The view.

const params = new URLSearchParams(location.search);
const screenName = params.get("screen") || "centre";
const statusOverlay = document.getElementById("status");

// Multisampling costs a software renderer (SwiftShader, llvmpipe) a third of its frame rate,
// and a GPU next to nothing: it is on unless the renderer is software, or ?antialias=0|1 says.
function softwareRenderer() {
  const gl = document.createElement("canvas").getContext("webgl2");
  if (!gl) return false;
  const info = gl.getExtension("WEBGL_debug_renderer_info");
  const name = String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
  const lose = gl.getExtension("WEBGL_lose_context");
  if (lose) lose.loseContext();
  return /swiftshader|llvmpipe|softpipe|software/i.test(name);
}
const antialias = params.has("antialias") ? params.get("antialias") !== "0" : !softwareRenderer();
const renderer = new THREE.WebGLRenderer({ antialias });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setSize(window.innerWidth, window.innerHeight);
document.body.appendChild(renderer.domElement);

const scene = new THREE.Scene();
scene.background = srgb(PALETTE.sky);
// Neutral light for the few lit things (kerbs, trees, posts), so that they keep their colour.
scene.add(new THREE.HemisphereLight(0xffffff, 0x9a9a9a, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.8);
sun.position.set(-0.4, -0.6, 1.0);
scene.add(sun);

const camera = new THREE.PerspectiveCamera(60, 1, 0.1, 1000);
camera.up.set(0, 0, 1);
const vehicles = new Vehicles(scene);

const view = {
  connected: false,
  protocolVersion: null,
  world: null,
  street: null,
  frames: [], // the newest last; at most two
  newestArrivalMs: 0,
  framesReceived: 0,
  lastSeq: null,
  drawn: null, // the newest frame shown in the last render
  reportedSeq: null,
  renderedAtMs: 0,
  paused: false,
  pausedAtMs: 0,
  // Pause on the first frame at or after this sim time [s]; `?hold=T` sets it from the start,
  // so that a window opened before a trial holds the picture at T.
  pauseAtT: params.has("hold") && Number.isFinite(Number(params.get("hold")))
    ? Number(params.get("hold")) : null,
  pauseAtTrial: null, // … of the trial with this index (null: whichever comes)
  deferredWorld: null, // {world} that came while paused (world null: the trial ended)
  camera: { position: [0, 0, 0], heading: 0, lean: 0 },
  drawnVehicles: [],
  probes: [], // [{rttMs, offsetNs}]
  socket: null,
  error: null,
};

function display() {
  return (view.world && view.world.display) || {};
}

// The fixed screen this window shows ({name, corners: {bl, br, tl}} in the rider frame), or
// null for a single window with a symmetric view.
function fixedScreen() {
  const screens = display().screens || [];
  return screens.find((s) => s.name === screenName) || null;
}

function unknownScreen() {
  const screens = display().screens || [];
  return screens.length > 0 && !fixedScreen();
}

function fitCamera() {
  const aspect = window.innerWidth / window.innerHeight;
  const hfov = THREE.MathUtils.degToRad(display().hfov_deg || 90);
  camera.aspect = aspect;
  camera.fov = THREE.MathUtils.radToDeg(2 * Math.atan(Math.tan(hfov / 2) / aspect));
  camera.near = display().near || 0.1;
  camera.far = display().far || 1000;
  camera.updateProjectionMatrix();
}

// A fixed screen's corners in the world: the rider frame (x along the heading, y to the
// left, z up) turns with the heading about the point on the road below the eye.
function screenCorners(screen, eye, heading) {
  const c = Math.cos(heading), s = Math.sin(heading);
  const world = ([x, y, z]) => new THREE.Vector3(eye[0] + c * x - s * y, eye[1] + s * x + c * y, z);
  return { bl: world(screen.corners.bl), br: world(screen.corners.br), tl: world(screen.corners.tl) };
}

// The off-axis view from the eye through a screen's rectangle (Kooima, "Generalized
// Perspective Projection", 2008): the camera faces the screen's plane, and the frustum's
// sides pass through the rectangle's edges, so the rectangle fills the window exactly. A
// window of another aspect than the screen's is stretched: the rectangle's corners stay on
// the window's corners.
function aimAtScreen(target, corners, eye) {
  const pe = new THREE.Vector3(...eye);
  const right = new THREE.Vector3().subVectors(corners.br, corners.bl).normalize();
  const up = new THREE.Vector3().subVectors(corners.tl, corners.bl).normalize();
  const normal = new THREE.Vector3().crossVectors(right, up).normalize(); // towards the eye
  const toBl = new THREE.Vector3().subVectors(corners.bl, pe);
  const toBr = new THREE.Vector3().subVectors(corners.br, pe);
  const toTl = new THREE.Vector3().subVectors(corners.tl, pe);
  const distance = -toBl.dot(normal);
  const near = display().near || 0.1;
  const far = display().far || 1000;
  const scale = near / distance;
  target.position.copy(pe);
  target.quaternion.setFromRotationMatrix(new THREE.Matrix4().makeBasis(right, up, normal));
  target.near = near;
  target.far = far;
  target.projectionMatrix.makePerspective(right.dot(toBl) * scale, right.dot(toBr) * scale,
                                          up.dot(toTl) * scale, up.dot(toBl) * scale, near, far);
  target.projectionMatrixInverse.copy(camera.projectionMatrix).invert();
}

window.addEventListener("resize", () => {
  if (renderer.xr.isPresenting) return; // the headset sizes its own views
  renderer.setSize(window.innerWidth, window.innerHeight);
  fitCamera();
});
fitCamera();

function setStatus(text) {
  statusOverlay.textContent = text;
  statusOverlay.hidden = !text;
}

function setWorld(world) {
  if (view.street) {
    scene.remove(view.street.group);
    view.street.dispose();
  }
  view.world = world;
  view.frames = [];
  view.drawn = null;
  view.reportedSeq = null;
  sounds.clear();
  vehicles.setTypes(world ? world.vehicle_types : {});
  view.street = world ? new Street(world) : null;
  if (view.street) scene.add(view.street.group);
  fitCamera();
  placeSyncPatch();
  offerHeadset();
  view.error = null;
  if (world && unknownScreen()) {
    const names = display().screens.map((s) => s.name).join(", ");
    const message = `this trial's ${display().preset} display has no screen "${screenName}": ` +
      `open /view?screen=NAME with one of ${names}`;
    view.error = { type: "error", code: "screen", message };
    setStatus(message);
    return;
  }
  setStatus(world ? "" : "waiting for the trial");
}

// Tell the loop once this trial's street is built and its shaders compiled (the first draw
// of a new street can take seconds in a software renderer): the trial waits for it before
// its first tick, so that the participant sees the street from the start.
function reportWorldReady(world, received) {
  if (view.street) renderer.compile(scene, camera);
  nextAnimationFrame(() => {
    send({ type: "world_ready", trial: world.trial, build_ms: performance.now() - received });
  });
}

// -- the clock handshake ------------------------------------------------------------------

function probeClock() {
  send({ type: "ping", t0: performance.now() });
}

function clockOffsetNs() {
  // server clock [ns] − this page's clock [ns], from the best recent probe.
  let best = null;
  for (const probe of view.probes) if (!best || probe.rttMs < best.rttMs) best = probe;
  return best ? best.offsetNs : null;
}

function onPong(message) {
  const t3 = performance.now();
  const t0 = message.t0;
  view.probes.push({ rttMs: t3 - t0, offsetNs: message.server_ns - ((t0 + t3) / 2) * 1e6 });
  if (view.probes.length > CLOCK_PROBE_WINDOW) view.probes.shift();
  view.probesAnswered += 1;
  if (view.probesAnswered < CLOCK_PROBES_AT_CONNECT) probeClock();
}

// -- the rest scene ------------------------------------------------------------------------
// Between trials the participant sees an even mid-grey field with the protocol's message and,
// for a timed rest, the whole seconds left, counted down on this page's own clock from the
// `rest` message's seconds_left. The next trial's world ends it.

const rest = {
  element: document.getElementById("rest"),
  message: document.getElementById("rest-message"),
  count: document.getElementById("rest-count"),
  endsAt: null, // performance.now() at the rest's end [ms], null: until the operator's Go
  timer: null,
};

function showRestCount() {
  if (rest.endsAt === null) {
    rest.count.textContent = "";
    return;
  }
  rest.count.textContent = String(Math.max(0, Math.ceil((rest.endsAt - performance.now()) / 1000)));
}

function startRest(message, received) {
  clearInterval(rest.timer);
  const left = typeof message.seconds_left === "number" ? message.seconds_left : null;
  rest.endsAt = left === null ? null : received + left * 1000;
  rest.message.textContent = typeof message.message === "string" ? message.message
    : left === null ? "Please wait" : "Rest";
  showRestCount();
  if (left !== null) rest.timer = setInterval(showRestCount, 100);
  rest.element.hidden = false;
}

function endRest() {
  clearInterval(rest.timer);
  rest.timer = null;
  rest.endsAt = null;
  rest.element.hidden = true;
}

function restView() {
  if (rest.element.hidden) return null;
  return { message: rest.message.textContent, count: rest.count.textContent };
}

// -- the connection -----------------------------------------------------------------------

function send(message) {
  if (view.socket && view.socket.readyState === WebSocket.OPEN) view.socket.send(JSON.stringify(message));
}

function connect() {
  const socket = new WebSocket(`ws://${location.host}/scene`);
  view.socket = socket;
  let probeTimer = null;
  socket.addEventListener("open", () => {
    send({ type: "subscribe", protocol: PROTOCOL, version: VERSION, screen: screenName });
  });
  socket.addEventListener("message", (event) => {
    const message = JSON.parse(event.data);
    switch (message.type) {
      case "hello":
        view.connected = true;
        view.protocolVersion = message.version;
        view.probes = [];
        view.probesAnswered = 0;
        probeClock();
        probeTimer = setInterval(probeClock, CLOCK_PROBE_PERIOD_MS);
        break;
      case "pong":
        onPong(message);
        break;
      case "world":
      case "end": {
        const received = performance.now();
        // A paused view keeps its picture: the next trial (or the wait for one) comes when
        // it is resumed.
        if (view.paused) view.deferredWorld = { world: message.type === "world" ? message : null };
        else setWorld(message.type === "world" ? message : null);
        if (message.type === "world") {
          endRest();
          reportWorldReady(message, received);
        } else closeReplay();
        break;
      }
      case "rest":
        startRest(message, performance.now());
        break;
      case "frame":
        takeFrame(message);
        break;
      case "replay":
        onReplay(message);
        break;
      case "error":
        view.error = message;
        setStatus(message.message);
        console.error(`bikesim: ${message.message}`);
        break;
    }
  });
  socket.addEventListener("close", (event) => {
    view.connected = false;
    clearInterval(probeTimer);
    if (event.code === 4001 || event.code === 4002) return; // refused: retrying cannot help
    if (!view.world) setStatus("waiting for bikesim");
    setTimeout(connect, RECONNECT_MS);
  });
}

function pauseAtThisTrial() {
  const trial = view.world && view.world.trial;
  return view.pauseAtTrial === null || Boolean(trial && trial.index === view.pauseAtTrial);
}

function takeFrame(frame) {
  if (view.paused) return;
  view.framesReceived += 1;
  view.lastSeq = frame.seq;
  view.frames.push(frame);
  if (view.frames.length > 2) view.frames.shift();
  view.newestArrivalMs = performance.now();
  if (view.pauseAtT !== null && frame.t >= view.pauseAtT && pauseAtThisTrial()) {
    // Hold exactly this frame: paused at its arrival, so that nothing is carried forward.
    view.pauseAtT = null;
    view.paused = true;
    view.pausedAtMs = view.newestArrivalMs;
  }
}

// -- drawing ------------------------------------------------------------------------------

function pointCamera(pose) {
  if (renderer.xr.isPresenting) {
    placeHeadset(pose);
    return;
  }
  const [x, y, z] = pose.eye;
  const screen = fixedScreen();
  if (screen) {
    // The screens are fixed to the room: they turn with the heading, never with the lean.
    aimAtScreen(camera, screenCorners(screen, pose.eye, pose.heading), pose.eye);
    view.camera = { position: [x, y, z], heading: pose.heading, lean: 0, screen: screen.name };
    return;
  }
  camera.position.set(x, y, z);
  camera.up.set(0, 0, 1);
  camera.lookAt(x + Math.cos(pose.heading), y + Math.sin(pose.heading), z);
  // Roll about the line of sight. The camera looks along its −z, so a positive rotation about
  // its z rolls it to the rider's left: a lean to the right is the negative rotation.
  camera.rotateZ(-pose.lean);
  view.camera = { position: [x, y, z], heading: pose.heading, lean: pose.lean };
}

function reportDrawn(animationFrameMs) {
  // The frame drawn in the previous animation frame reached the screen by this one's start,
  // and not before its drawing was handed over.
  const presentedMs = Math.max(animationFrameMs, view.renderedAtMs);
  const frame = view.drawn;
  if (!frame || frame.seq === view.reportedSeq) return;
  const offset = clockOffsetNs();
  if (offset === null) return;
  view.reportedSeq = frame.seq;
  send({ type: "drawn", seq: frame.seq, tick: frame.tick, mono_ns: frame.mono_ns,
         drawn_ns: Math.round(presentedMs * 1e6 + offset) });
}

// -- sound and the sync patch ---------------------------------------------------------------

// Of a room of fixed screens, the centre's window plays the sound (one listener, facing
// along the heading, for the whole room) for the vehicles on any of its screens; a single
// window plays its own.
function soundingWindow() {
  return !fixedScreen() || screenName === "centre";
}

function audible(type) {
  const sound = display().sound;
  return Boolean(sound && sound[type]);
}

function frustumOf(target) {
  target.updateMatrixWorld();
  return new THREE.Frustum().setFromProjectionMatrix(
    new THREE.Matrix4().multiplyMatrices(target.projectionMatrix, target.matrixWorldInverse));
}

const scratchCamera = new THREE.PerspectiveCamera();

function viewFrusta(pose) {
  if (!fixedScreen()) return [frustumOf(camera)];
  return display().screens.map((screen) => {
    aimAtScreen(scratchCamera, screenCorners(screen, pose.eye, pose.heading), pose.eye);
    return frustumOf(scratchCamera);
  });
}

function inViewOf(frusta) {
  return ([, type, x, y, z, , , length, width]) => {
    const height = (view.world.vehicle_types[type] || {}).height || 1.5;
    const sphere = new THREE.Sphere(new THREE.Vector3(x, y, z + height / 2),
                                    Math.hypot(length, width, height) / 2);
    return frusta.some((frustum) => frustum.intersectsSphere(sphere));
  };
}

function eyeVelocity() {
  const [previous, newest] = view.frames.length === 2 ? view.frames : [null, null];
  if (!previous || !(newest.t > previous.t)) return [0, 0];
  const span = newest.t - previous.t;
  return [(newest.eye[0] - previous.eye[0]) / span, (newest.eye[1] - previous.eye[1]) / span];
}

const sounds = new Sounds(camera);
const soundNotice = document.getElementById("sound-notice");
function resumeSound() {
  const context = sounds.context();
  if (context && context.state !== "running") context.resume();
}
window.addEventListener("pointerdown", resumeSound);
window.addEventListener("keydown", resumeSound);

function showSound(pose) {
  if (soundingWindow() && view.world) {
    sounds.update(pose.vehicles, audible, inViewOf(viewFrusta(pose)), pose.eye, eyeVelocity());
  } else {
    sounds.clear();
  }
  const context = sounds.context();
  // Browsers start audio only after a click or a key on the page.
  soundNotice.hidden = !(context && context.state !== "running");
}

const syncPatch = document.getElementById("sync-patch");
function placeSyncPatch() {
  const patch = display().sync_patch;
  syncPatch.hidden = !patch;
  if (!patch) return;
  const [vertical, horizontal] = patch.corner.split("_");
  Object.assign(syncPatch.style, { top: "", bottom: "", left: "", right: "" });
  syncPatch.style[vertical] = "0";
  syncPatch.style[horizontal] = "0";
  syncPatch.style.width = syncPatch.style.height = `${patch.size_px}px`;
  syncPatch.style.background = "#000";
}

// -- a headset: the hmd preset --------------------------------------------------------------

// With `preset: hmd` the page draws through WebXR's immersive-vr where the browser offers it
// (a headset connected, a secure context: 127.0.0.1, localhost or https). A session needs a
// user gesture, so the page shows an "Enter VR" button. While it presents, the headset's
// `local` reference space (its origin where the head was when the session began, y up,
// looking along −z) is placed at the rider's eye and heading from the frames, and the headset
// adds the head's own turning and moving on top: the frames' eye is a point in the world, and
// `local-floor` would put the eye at the participant's own standing height above the road.
// The lean is not added: the headset shows the head's own roll (a leaning rig leans the head
// with it), and a picture rolled on top would roll with no motion the head feels. The rig is
// a parent of the camera, so three.js places both eyes' views in the world within the same
// animation frame. Where no headset is offered, the page
// says why in one line and draws the single-screen view.

const headset = {
  state: null, // null (not the hmd preset), "checking", "unavailable", "offered" or "presenting"
  notice: null, // the line shown: why no headset draws the view
};
// The local reference space's place in the world: at the eye, its −z along the heading.
const headsetRig = new THREE.Group();

const headsetNotice = document.createElement("div");
Object.assign(headsetNotice.style, {
  position: "fixed", left: "12px", top: "12px", zIndex: "2", padding: "6px 12px",
  borderRadius: "4px", background: "rgba(30, 30, 30, 0.75)", color: "#eee",
  font: "13px/1.4 system-ui, sans-serif",
});
headsetNotice.id = "xr-notice";
headsetNotice.hidden = true;
const enterVrButton = document.createElement("button");
Object.assign(enterVrButton.style, {
  position: "fixed", left: "50%", bottom: "24px", transform: "translateX(-50%)", zIndex: "4",
  padding: "12px 28px", font: "20px system-ui, sans-serif", cursor: "pointer",
});
enterVrButton.id = "enter-vr";
enterVrButton.textContent = "Enter VR";
enterVrButton.hidden = true;
enterVrButton.addEventListener("click", enterHeadset);
document.body.append(headsetNotice, enterVrButton);

function hmdPreset() {
  return display().preset === "hmd";
}

// On each world: ask the browser once whether it offers a headset, and show the choice.
async function offerHeadset() {
  if (!view.world) return; // between trials: keep what is shown, and a session presenting
  if (!hmdPreset()) {
    if (renderer.xr.isPresenting) renderer.xr.getSession().end();
    headset.state = null;
    showHeadsetChoice();
    return;
  }
  if (headset.state !== null) {
    showHeadsetChoice();
    return;
  }
  headset.state = "checking";
  const reason = await whyNoHeadset();
  headset.state = reason === null ? "offered" : "unavailable";
  headset.notice = reason === null ? null
    : `this browser offers no immersive-vr headset: ${reason}; showing the single view`;
  renderer.xr.enabled = reason === null;
  showHeadsetChoice();
}

// null when the browser offers an immersive-vr session, else why it does not.
async function whyNoHeadset() {
  if (!navigator.xr) {
    return window.isSecureContext ? "it has no WebXR (navigator.xr)"
      : "WebXR needs a secure context: open the view at 127.0.0.1 or localhost";
  }
  try {
    if (await navigator.xr.isSessionSupported("immersive-vr")) return null;
    return 'isSessionSupported("immersive-vr") is false';
  } catch (error) {
    return `isSessionSupported("immersive-vr") failed: ${error.message}`;
  }
}

function showHeadsetChoice() {
  const hmd = hmdPreset() && headset.state !== null;
  enterVrButton.hidden = !(hmd && headset.state === "offered");
  headsetNotice.hidden = !(hmd && headset.notice !== null && headset.state !== "presenting");
  headsetNotice.textContent = headset.notice || "";
}

async function enterHeadset() {
  if (headset.state !== "offered") return;
  try {
    const session = await navigator.xr.requestSession("immersive-vr", { requiredFeatures: ["local"] });
    renderer.xr.setReferenceSpaceType("local");
    await renderer.xr.setSession(session);
    headsetRig.add(camera);
    headset.state = "presenting";
    headset.notice = null;
    session.addEventListener("end", leaveHeadset);
  } catch (error) {
    // Offered still: the button stays, to try again.
    headset.notice = `the headset refused a session: ${error.message}; showing the single view`;
  }
  showHeadsetChoice();
}

function leaveHeadset() {
  headsetRig.remove(camera);
  // Ended by a trial of another preset (see offerHeadset), or by the participant.
  headset.state = view.world && !hmdPreset() ? null : "offered";
  renderer.setSize(window.innerWidth, window.innerHeight);
  fitCamera();
  showHeadsetChoice();
}

// The local space's origin at the eye, and its axes (x right, y up, z back) in the world: right
// of the heading, up, and against the heading.
function placeLocalSpace(target, eye, heading) {
  const c = Math.cos(heading), s = Math.sin(heading);
  target.position.set(...eye);
  target.quaternion.setFromRotationMatrix(new THREE.Matrix4().makeBasis(
    new THREE.Vector3(s, -c, 0), new THREE.Vector3(0, 0, 1), new THREE.Vector3(-c, -s, 0)));
  target.updateMatrixWorld(true);
}

function placeHeadset(pose) {
  placeLocalSpace(headsetRig, pose.eye, pose.heading);
  view.camera = { position: [...pose.eye], heading: pose.heading, lean: 0, xr: true };
}

// Where the headset's view is in the world for the rider's eye and heading and a head pose
// in the local space (position [m], orientation a quaternion [x, y, z, w]), composed as
// three.js composes a presenting camera with its parent: {position, forward, up}.
function headsetViewAt(eye, heading, headPosition, headOrientation) {
  const origin = new THREE.Group();
  const head = new THREE.Object3D();
  origin.add(head);
  placeLocalSpace(origin, eye, heading);
  head.position.set(...headPosition);
  head.quaternion.set(...headOrientation);
  head.updateMatrixWorld(true);
  const axis = (x, y, z) => new THREE.Vector3(x, y, z).transformDirection(head.matrixWorld).toArray();
  return { position: new THREE.Vector3().setFromMatrixPosition(head.matrixWorld).toArray(),
           forward: axis(0, 0, -1), up: axis(0, 1, 0) };
}

// While a headset presents, the window's animation frames may stop: the session's run on.
function nextAnimationFrame(callback) {
  const session = renderer.xr.getSession();
  return session ? session.requestAnimationFrame(callback) : requestAnimationFrame(callback);
}

// ---------------------------------------------------------------------------------------
// The replay's controls. Only `bikesim view` sends `replay` messages (a live run never does),
// so only a replay's window shows the bar, and a participant's shows nothing but the street:
// play and pause, a timeline to seek on, the speed, and the rider's eye or a free camera
// (drag to orbit, right-drag to pan, wheel to zoom). The replay process keeps the clock; the
// bar only asks it (`replay_control`) and shows what it says (`replay`) and what is drawn.

const REPLAY_SPEEDS = [0.25, 0.5, 1, 2, 4]; // times real time; --speed adds its own
const FREE_CAMERA_TARGET_M = 10; // the free camera starts at the eye, orbiting this far ahead
const FREE_CAMERA_MAX_POLAR = Math.PI / 2 - 0.02; // [rad] from above: never below what it orbits
const FREE_CAMERA_LAYER = 1; // what only the free camera draws: the rider, unseen from the eye
const RIDER_MARKER_COLOUR = [255, 140, 0];

const replay = {
  state: null, // the newest `replay` message: {t, duration, playing, speed}
  bar: null, // its elements, once a replay has begun
  mode: "eye", // or "free"
  freeCamera: null,
  controls: null,
  riderMarker: null,
  scrubbing: false, // the timeline is being dragged: drawn frames do not move it
};

function formatSeconds(t) {
  return `${t.toFixed(2)} s`;
}

function sendReplayControl(fields) {
  send({ type: "replay_control", version: VERSION, ...fields });
}

function onReplay(message) {
  const resumed = message.playing && !(replay.state && replay.state.playing);
  // The motion is carried forward from now, not from when the held frame came.
  if (resumed) view.newestArrivalMs = Math.max(view.newestArrivalMs, performance.now());
  replay.state = message;
  if (!replay.bar) buildReplayBar();
  showReplayState();
}

// How fast the trial's time runs on this page's clock: 1 live, the replay's speed, 0 paused.
function playbackRate() {
  if (!replay.state) return 1;
  return replay.state.playing ? replay.state.speed : 0;
}

function replayElement(tag, id, attributes = {}) {
  const element = document.createElement(tag);
  element.id = id;
  for (const [name, value] of Object.entries(attributes)) element.setAttribute(name, value);
  return element;
}

function buildReplayBar() {
  const root = replayElement("div", "replay-bar", { role: "toolbar", "aria-label": "replay" });
  const play = replayElement("button", "replay-play", { type: "button" });
  const timeline = replayElement("input", "replay-timeline",
                                 { type: "range", min: "0", step: "0.001", "aria-label": "time" });
  const time = replayElement("span", "replay-time");
  const speed = replayElement("select", "replay-speed", { "aria-label": "speed" });
  const eye = replayElement("button", "replay-eye", { type: "button" });
  const free = replayElement("button", "replay-free", { type: "button" });
  eye.textContent = "rider's eye";
  free.textContent = "free camera";
  root.append(play, timeline, time, speed, eye, free);
  document.body.appendChild(root);
  replay.bar = { root, play, timeline, time, speed, eye, free };

  play.addEventListener("click", () => sendReplayControl({ playing: !replay.state.playing }));
  const seek = () => sendReplayControl({ seek: Number(timeline.value) });
  timeline.addEventListener("pointerdown", () => { replay.scrubbing = true; });
  timeline.addEventListener("input", () => {
    time.textContent = `${formatSeconds(Number(timeline.value))} / ${formatSeconds(replay.state.duration)}`;
    seek();
  });
  timeline.addEventListener("change", () => {
    replay.scrubbing = false;
    seek();
  });
  speed.addEventListener("change", () => sendReplayControl({ speed: Number(speed.value) }));
  eye.addEventListener("click", () => setCameraMode("eye"));
  free.addEventListener("click", () => setCameraMode("free"));
  setCameraMode("eye");
}

function showReplayState() {
  const { play, timeline, time, speed } = replay.bar;
  const state = replay.state;
  play.textContent = state.playing ? "❚❚ pause" : "▶ play";
  timeline.max = String(state.duration);
  if (!replay.scrubbing) timeline.value = String(state.t);
  time.textContent = `${formatSeconds(Number(timeline.value))} / ${formatSeconds(state.duration)}`;
  const speeds = [...new Set([...REPLAY_SPEEDS, state.speed])].sort((a, b) => a - b);
  if (speed.options.length !== speeds.length) {
    speed.replaceChildren(...speeds.map((s) => new Option(`${s}×`, String(s))));
  }
  speed.value = String(state.speed);
}

// Called once per drawn frame: the timeline follows the frame drawn, and the free camera
// sees where the rider is.
function showReplayFrame(frame, pose) {
  if (!replay.bar) return;
  if (!replay.scrubbing) {
    replay.bar.timeline.value = String(frame.t);
    replay.bar.time.textContent = `${formatSeconds(frame.t)} / ${formatSeconds(replay.state.duration)}`;
  }
  if (replay.mode === "free") placeRiderMarker(pose);
}

// The ridden vehicle's footprint, up to the eye, leaning with it: seen by the free camera only.
function placeRiderMarker(pose) {
  const rider = (view.world && view.world.rider) || {};
  if (!replay.riderMarker) {
    const box = new THREE.Mesh(unitBox, unlit(RIDER_MARKER_COLOUR));
    box.layers.set(FREE_CAMERA_LAYER);
    replay.riderMarker = new THREE.Group().add(box);
    scene.add(replay.riderMarker);
  }
  const [box] = replay.riderMarker.children;
  const length = rider.length || 1.8, width = rider.width || 0.6;
  const height = rider.eye_height || pose.eye[2];
  box.scale.set(length, width, height);
  box.position.set(0, 0, height / 2);
  // The eye is eye_back behind the front; the footprint's centre half a length behind it.
  const back = length / 2 - (rider.eye_back || 0);
  replay.riderMarker.position.set(pose.eye[0] - back * Math.cos(pose.heading),
                                  pose.eye[1] - back * Math.sin(pose.heading), 0);
  replay.riderMarker.rotation.set(pose.lean, 0, pose.heading, "ZYX");
}

function setCameraMode(mode) {
  if (mode === "free") startFreeCamera();
  replay.mode = mode;
  if (replay.controls) replay.controls.enabled = mode === "free";
  if (replay.riderMarker) replay.riderMarker.visible = mode === "free";
  replay.bar.eye.setAttribute("aria-pressed", String(mode === "eye"));
  replay.bar.free.setAttribute("aria-pressed", String(mode === "free"));
}

// The free camera starts where the eye is, looking along the heading; the eye's own camera
// is never moved by it, so going back to the eye is exactly the rider's view again.
function startFreeCamera() {
  if (!replay.freeCamera) {
    replay.freeCamera = new THREE.PerspectiveCamera();
    replay.freeCamera.up.set(0, 0, 1); // before the controls, which orbit about camera.up
    replay.freeCamera.layers.enable(FREE_CAMERA_LAYER);
    replay.controls = new OrbitControls(replay.freeCamera, renderer.domElement);
    replay.controls.screenSpacePanning = false; // pan along the ground
    replay.controls.maxPolarAngle = FREE_CAMERA_MAX_POLAR; // and never below it
  }
  fitFreeCamera();
  const [x, y, z] = view.camera.position;
  const heading = view.camera.heading;
  replay.freeCamera.position.set(x, y, z);
  replay.controls.target.set(x + FREE_CAMERA_TARGET_M * Math.cos(heading),
                             y + FREE_CAMERA_TARGET_M * Math.sin(heading), z);
  replay.controls.update();
}

function fitFreeCamera() {
  const free = replay.freeCamera;
  if (!free) return;
  free.fov = camera.fov;
  free.aspect = window.innerWidth / window.innerHeight;
  free.near = display().near || 0.1;
  free.far = display().far || 1000;
  free.updateProjectionMatrix();
}
window.addEventListener("resize", fitFreeCamera);

// The camera the picture is drawn with: the eye's, unless a replay's bar chose the free one.
function shownCamera() {
  return replay.mode === "free" && replay.freeCamera ? replay.freeCamera : camera;
}

// A replay's end (it was left alone to its last frame): the bar goes with it.
function closeReplay() {
  if (replay.bar) {
    setCameraMode("eye");
    replay.bar.root.remove();
  }
  replay.bar = null;
  replay.state = null;
}

function replayView() {
  if (!replay.state) return null;
  const { t, duration, playing, speed } = replay.state;
  return { t, duration, playing, speed, camera: replay.mode, bar: Boolean(replay.bar),
           rider_colour: RIDER_MARKER_COLOUR };
}

function shownCameraView() {
  const shown = shownCamera();
  return {
    mode: shown === camera ? "eye" : "free",
    matrix_world: shown.matrixWorld.toArray(),
    projection: shown.projectionMatrix.toArray(),
  };
}

function render(timestampMs) {
  reportDrawn(timestampMs);
  const newest = view.frames[view.frames.length - 1];
  if (newest) {
    const cap = display().max_extrapolation_s ?? DEFAULT_MAX_EXTRAPOLATION_S;
    const now = view.paused ? view.pausedAtMs : performance.now();
    const dt = Math.min(cap, Math.max(0, (playbackRate() * (now - view.newestArrivalMs)) / 1000));
    const pose = extrapolate(newest, view.frames[view.frames.length - 2], dt);
    pointCamera(pose);
    vehicles.show(pose.vehicles);
    showSound(pose);
    view.drawnVehicles = pose.vehicles.map(([id, , x, y, z, heading]) => [id, x, y, z, heading]);
    view.drawn = newest;
    syncPatch.style.background = newest.patch ? "#fff" : "#000";
    showReplayFrame(newest, pose);
  }
  renderer.render(scene, shownCamera());
  view.renderedAtMs = performance.now();
}

renderer.setAnimationLoop(render);
connect();

// -- what tests and the replay see --------------------------------------------------------

function positionalAudioCount() {
  let count = 0;
  scene.traverse((o) => { if (o instanceof THREE.PositionalAudio) count += 1; });
  return count;
}

window.bikesimView = {
  state() {
    const drawn = view.drawn;
    return {
      screen: screenName,
      antialias,
      connected: view.connected,
      protocol_version: view.protocolVersion,
      world_received: view.world !== null,
      trial: view.world ? view.world.trial : null,
      frames_received: view.framesReceived,
      last_seq: view.lastSeq,
      drawn_seq: drawn ? drawn.seq : null,
      t: drawn ? drawn.t : null,
      phase: drawn ? drawn.phase : null,
      vehicles: vehicles.byId.size,
      roadside: view.street ? { ...view.street.roadside } : { trees: 0, posts: 0 },
      camera: {
        ...view.camera,
        hfov_deg: display().hfov_deg || 90,
        vfov_deg: camera.fov,
        aspect: camera.aspect,
        near: camera.near,
        far: camera.far,
      },
      drawn_vehicles: view.drawnVehicles,
      clock_offset_ns: clockOffsetNs(),
      palette: PALETTE,
      paused: view.paused,
      error: view.error,
      audio: { sources: positionalAudioCount(), context: sounds.context() ? sounds.context().state : null },
      sync_patch: syncPatch.hidden ? null : syncPatch.style.background,
      xr: headset.state,
      replay: replayView(),
      shown_camera: shownCameraView(),
      rest: restView(),
    };
  },
  // The ids of the vehicles that carry a sound source now.
  // What each sounding vehicle's source is set to: its engine's pitch [Hz] and the Doppler
  // factor on its tyre noise, and its panner's distance model.
  soundingVehicles() {
    return [...sounds.byId.entries()].sort(([a], [b]) => (a < b ? -1 : 1)).map(([id, sound]) => ({
      id, engine_hz: sound.engineHz, doppler: sound.doppler,
      distance_model: sound.audio.getDistanceModel(), ref_distance: sound.audio.getRefDistance(),
      rolloff: sound.audio.getRolloffFactor(),
    }));
  },
  headsetViewAt,
  pause() {
    view.pauseAtT = null;
    if (!view.paused) {
      view.paused = true;
      view.pausedAtMs = performance.now();
    }
  },
  // Keep taking frames until the first whose t ≥ `t` [s] (of the trial whose world's
  // trial.index is `trial`, if given), then hold it as pause() does.
  pauseAt(t, trial = null) {
    if (view.paused) return;
    view.pauseAtT = t;
    view.pauseAtTrial = trial;
    const newest = view.frames[view.frames.length - 1];
    if (newest && newest.t >= t && pauseAtThisTrial()) this.pause();
  },
  resume() {
    view.pauseAtT = null;
    if (view.paused) {
      // Carry on from the frame shown, as if it had just arrived.
      view.newestArrivalMs += performance.now() - view.pausedAtMs;
      view.paused = false;
      if (view.deferredWorld) setWorld(view.deferredWorld.world);
      view.deferredWorld = null;
    }
  },
};
