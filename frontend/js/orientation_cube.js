// A CSS-3D cube that shows the board's attitude to gravity: each side is one of the board's
// faces (+X … −Z), the cube turned so that the side the accelerometer measures up is up on the
// screen. The accelerometer says nothing about heading, so the cube turns by the shortest
// rotation from the board's rest pose (+Z up) to the measured up direction: the faces up and
// down are always the board's. No library, no canvas: six divs with their placement in
// css/wizard.css and one matrix3d set through the CSSOM (the CSP forbids style= markup).

/** @typedef {[number, number, number]} Vec3 */
/** @typedef {[Vec3, Vec3, Vec3]} Mat3 rows */

/** The six sides, named by the face the wizard asks to have *up* when this side lies down. */
export const SIDES = [
  { side: "+X", face: "x_down" },
  { side: "-X", face: "x_up" },
  { side: "+Y", face: "y_down" },
  { side: "-Y", face: "y_up" },
  { side: "+Z", face: "z_down" },
  { side: "-Z", face: "z_up" },
];

/** Body (and world N-W-Up) axes -> CSS axes (x right, y down, z toward the viewer): X right,
 * Y toward the viewer, Z (up) up the screen. A proper rotation: CSS's axes are right-handed too.
 * @type {Mat3} */
const BODY_TO_CSS = [
  [1, 0, 0],
  [0, 0, -1],
  [0, 1, 0],
];
const VIEW_ELEVATION_DEG = 24; // the camera looks down on the cube this much …
const VIEW_AZIMUTH_DEG = -32; // … and from this far round to the side, so three sides show

/** @param {Mat3} a @param {Mat3} b @returns {Mat3} */
function mul(a, b) {
  return /** @type {Mat3} */ (a.map((row) => [0, 1, 2].map((j) => row[0] * b[0][j] + row[1] * b[1][j] + row[2] * b[2][j])));
}

/** @param {Mat3} a @returns {Mat3} */
const transpose = (a) => /** @type {Mat3} */ ([0, 1, 2].map((i) => [a[0][i], a[1][i], a[2][i]]));

/** Rodrigues' rotation about a unit axis by angle_rad. @param {Vec3} k @param {number} angle_rad @returns {Mat3} */
function rotation(k, angle_rad) {
  const c = Math.cos(angle_rad), s = Math.sin(angle_rad), v = 1 - c;
  const [x, y, z] = k;
  return [
    [c + x * x * v, x * y * v - z * s, x * z * v + y * s],
    [y * x * v + z * s, c + y * y * v, y * z * v - x * s],
    [z * x * v - y * s, z * y * v + x * s, c + z * z * v],
  ];
}

/**
 * Body -> world (N-W-Up) rotation that takes the measured up direction `up` (body axes) to the
 * vertical by the shortest turn: axis up × ẑ, angle acos(up·ẑ). Upside down (+Z down) it is the
 * half turn about X, the bench board's own "−z" pose (simulator/bench.py).
 * @param {number[] | null | undefined} up
 * @returns {Mat3}
 */
export function bodyToWorld(up) {
  const n = up ? Math.hypot(up[0], up[1], up[2]) : 0;
  if (!up || !(n > 0)) return [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
  const u = /** @type {Vec3} */ ([up[0] / n, up[1] / n, up[2] / n]);
  const axis = /** @type {Vec3} */ ([u[1], -u[0], 0]); // u × ẑ
  const s = Math.hypot(axis[0], axis[1]);
  const angle_rad = Math.atan2(s, u[2]);
  if (s < 1e-9) return u[2] > 0 ? [[1, 0, 0], [0, 1, 0], [0, 0, 1]] : rotation([1, 0, 0], Math.PI);
  return rotation([axis[0] / s, axis[1] / s, 0], angle_rad);
}

/** The camera: about the screen's vertical by the azimuth, then tilted to look down. @returns {Mat3} */
function view() {
  const el = (-VIEW_ELEVATION_DEG * Math.PI) / 180; // CSS rotateX(-a): the top tips toward the viewer
  const az = (VIEW_AZIMUTH_DEG * Math.PI) / 180;
  const rx = rotation([1, 0, 0], el);
  const ry = rotation([0, 1, 0], az);
  return mul(rx, ry);
}

/**
 * The cube's CSS transform for the measured up direction: view · P · R · Pᵀ, P the body -> CSS
 * map, R = bodyToWorld(up), as a column-major matrix3d.
 * @param {number[] | null | undefined} up
 */
export function cubeTransform(up) {
  const m = mul(view(), mul(BODY_TO_CSS, mul(bodyToWorld(up), transpose(BODY_TO_CSS))));
  const f = (/** @type {number} */ x) => (Math.abs(x) < 1e-9 ? "0" : x.toFixed(6));
  const cols = [0, 1, 2].map((j) => `${f(m[0][j])}, ${f(m[1][j])}, ${f(m[2][j])}, 0`);
  return `matrix3d(${cols.join(", ")}, 0, 0, 0, 1)`;
}

/** The cube's markup: a stage (the perspective) holding the cube and its six sides. */
export function cubeMarkup() {
  const sides = SIDES.map(
    (s) => `<div class="cube-side" data-side="${s.side}" data-face="${s.face}" title="the ${s.side.replace("-", "−")} face">${s.side.replace("-", "−")}</div>`,
  ).join("");
  return `<div class="cube-stage" aria-hidden="true"><div class="cube" data-testid="wizard-cube">${sides}</div></div>`;
}

/**
 * Turn `cube` to the measured up direction and mark its sides: `target` the side to set down
 * now, `now` the side down now, `done` the faces already recorded.
 * @param {HTMLElement} cube
 * @param {{ up: number[] | null, target: string | null, now: string | null, done: Set<string> }} pose
 */
export function poseCube(cube, pose) {
  cube.style.transform = cubeTransform(pose.up); // CSSOM, not markup: the CSP allows it
  for (const el of /** @type {NodeListOf<HTMLElement>} */ (cube.querySelectorAll(".cube-side"))) {
    const face = el.dataset.face || "";
    el.classList.toggle("target", face === pose.target);
    el.classList.toggle("now", face === pose.now);
    el.classList.toggle("done", pose.done.has(face));
  }
}
