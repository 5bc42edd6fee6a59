// The dashboard: pick or upload a robot, move its joints, solve IK and plot every solution,
// and see the gravity torques each joint must exert against its effort limit.
// It talks to the service through the public API only (see api.js).
//
// Names and messages from the service (a URDF's robot, link and joint names, warnings,
// problem details) reach the page as text only: every element is built with
// createElement/textContent, never from an HTML string.

import * as api from './api.js';
import { PALETTE, Viewer } from './viewer.js';

const COURSE_Q = [0.5, 1, -0.8, 0.2, -0.4, 0.6];
const MOVING = new Set(['revolute', 'continuous', 'prismatic']);
const DEG = 180 / Math.PI;
const LIMIT_TOLERANCE = 1e-9;

const $ = (id) => document.getElementById(id);
const fmt = (v, digits = 4) => {
  const s = v.toFixed(digits);
  return s === `-${(0).toFixed(digits)}` ? (0).toFixed(digits) : s;
};

/**
 * A new element: `props` are DOM properties (className, textContent, title, type, …) set as
 * properties, never parsed; `dataset` and `attrs` go through the DOM API too.
 */
function el(tag, props = {}, children = []) {
  const { dataset, attrs, ...rest } = props;
  const element = Object.assign(document.createElement(tag), rest);
  for (const [k, v] of Object.entries(dataset || {})) element.dataset[k] = v;
  for (const [k, v] of Object.entries(attrs || {})) element.setAttribute(k, v);
  element.append(...children);
  return element;
}

const state = {
  robots: [],
  summary: null,
  base: null,
  tip: null,
  joints: [], // chain joints (summary entries), base to tip
  q: [], // radians (metres for prismatic joints), as the API takes them
  pose: null, // last FK answer
  gravity: null, // last /gravity answer shown
  ik: null, // last IK answer
  selected: -1,
  shownFrames: new Set(),
  degrees: false, // display revolute joint values in degrees
};

const viewer = new Viewer($('viewport'));

// ---------- status and errors ----------

function setStatus(text) {
  $('status').textContent = text;
}

/** An error as one line of text: the service's problem title, status and detail. */
function problemText(error) {
  const problem = error.problem;
  return problem ? `${problem.title || 'Error'} (${problem.status}): ${problem.detail}` : String(error.message || error);
}

/** Shows an error in `box` (the page's alert by default), or hides it for `null`. */
function showError(error, box = $('error')) {
  if (!error) {
    box.hidden = true;
    box.textContent = '';
    return;
  }
  box.textContent = problemText(error);
  box.hidden = false;
}

/** Fills a list with one text item per string; hides it when there is none. */
function fillList(list, items) {
  const strings = Array.isArray(items) ? items.map((w) => (typeof w === 'string' ? w : JSON.stringify(w))) : [];
  list.replaceChildren(...strings.map((w) => el('li', { textContent: w })));
  return strings.length;
}

function showRobotWarnings(summary) {
  const n = fillList($('warnings-list'), summary.warnings);
  $('warnings-count').textContent = `(${n})`;
  $('warnings').hidden = n === 0;
}

// ---------- units ----------

const isAngular = (joint) => joint.type !== 'prismatic';
const unitOf = (joint) => (!isAngular(joint) ? 'm' : state.degrees ? 'deg' : 'rad');
const toDisplay = (joint, v) => (state.degrees && isAngular(joint) ? v * DEG : v);
const fromDisplay = (joint, v) => (state.degrees && isAngular(joint) ? v / DEG : v);
const fmtJoint = (joint, v) => fmt(toDisplay(joint, v), state.degrees && isAngular(joint) ? 3 : 4);

// ---------- chain and joints ----------

/** Moving, non-mimic joints from base to tip, as the service orders q. */
function chainJoints(summary, base, tip) {
  const links = new Map(summary.links.map((l) => [l.name, l]));
  const joints = new Map(summary.joints.map((j) => [j.name, j]));
  const above = new Set();
  for (let l = base; l; ) {
    above.add(l);
    const pj = links.get(l).parent_joint;
    l = pj ? joints.get(pj).parent : null;
  }
  const down = [];
  for (let l = tip; !above.has(l); ) {
    const pj = links.get(l).parent_joint;
    if (!pj) return null;
    down.push(joints.get(pj));
    l = joints.get(pj).parent;
  }
  return down.reverse().filter((j) => MOVING.has(j.type) && !j.mimic);
}

/** The joint's position limits, or null when it has none. */
function jointLimits(joint) {
  const l = joint.limits;
  if (l && Number.isFinite(l.lower) && Number.isFinite(l.upper)) return [l.lower, l.upper];
  return null;
}

function jointRange(joint) {
  return jointLimits(joint) || (joint.type === 'prismatic' ? [-1, 1] : [-Math.PI, Math.PI]);
}

const outsideLimits = (joint, v) => {
  const limits = jointLimits(joint);
  return !!limits && (v < limits[0] - LIMIT_TOLERANCE || v > limits[1] + LIMIT_TOLERANCE);
};

/**
 * A deterministic, generic starting value for joint `i`: 0.4·(1 + 0.25·i), that is 0.4, 0.5,
 * 0.6, 0.7, 0.8, 0.9, … rad (or m), away from 0 and from multiples of π/2, where arms such
 * as the UR family are singular (UR5 at q = 0 has two IK solutions, here eight); moved
 * inside the limits when it falls outside them.
 */
function genericValue(joint, i) {
  const value = 0.4 * (1 + 0.25 * i);
  const limits = jointLimits(joint);
  if (!limits || (value >= limits[0] && value <= limits[1])) return value;
  const [lower, upper] = limits;
  return lower + (upper - lower) * (i % 2 ? 0.38 : 0.62);
}

function startPose(joints) {
  const chain = state.summary.default_chain;
  const courseChain = state.summary.id === 'cobot' && chain && chain.base === state.base && chain.tip === state.tip;
  if (courseChain && joints.length === COURSE_Q.length) return COURSE_Q.slice();
  return joints.map(genericValue);
}

function buildJointControls() {
  const box = $('joints');
  const rows = state.joints.map((joint, i) => {
    const [min, max] = jointRange(joint).map((v) => toDisplay(joint, v));
    const step = state.degrees && isAngular(joint) ? '0.01' : '0.0001';
    const slider = el('input', { type: 'range', id: `q-${i}`, min: String(min), max: String(max), step });
    const number = el('input', { type: 'number', id: `qn-${i}`, step });
    number.setAttribute('aria-label', `q${i + 1} ${joint.name} value (${unitOf(joint)})`);
    const label = el('label', { htmlFor: `q-${i}` }, [
      `q${i + 1} `,
      el('span', { className: 'name', textContent: joint.name }),
      ' ',
      el('span', { className: 'type', textContent: `(${joint.type}, ${unitOf(joint)})` }),
    ]);
    slider.addEventListener('input', () => setJoint(i, fromDisplay(joint, Number(slider.value)), 'slider'));
    number.addEventListener('change', () => {
      const v = Number(number.value);
      if (number.value.trim() !== '' && Number.isFinite(v)) setJoint(i, fromDisplay(joint, v), 'number');
    });
    return el('div', { className: 'joint' }, [label, slider, number]);
  });
  box.replaceChildren(...rows);
  $('chain-label').textContent = state.joints.length
    ? `${state.base} → ${state.tip}: ${state.joints.length} joint${state.joints.length === 1 ? '' : 's'}`
    : `${state.base} → ${state.tip}: no moving joints`;
  syncJointControls();
}

function syncJointControls(skip = null) {
  state.q.forEach((v, i) => {
    const joint = state.joints[i];
    const slider = $(`q-${i}`);
    const number = $(`qn-${i}`);
    if (skip !== `slider-${i}`) slider.value = String(toDisplay(joint, v));
    if (skip !== `number-${i}`) number.value = fmtJoint(joint, v);
    const outside = outsideLimits(joint, v);
    number.classList.toggle('out-of-limits', outside);
    number.setAttribute('aria-invalid', String(outside));
    const limits = jointLimits(joint);
    const range = limits ? `[${limits.map((l) => fmtJoint(joint, l)).join(', ')}] ${unitOf(joint)}` : '';
    number.title = outside ? `Outside the joint limits ${range}` : limits ? `Limits ${range}` : 'No position limits';
  });
}

function setJoint(i, value, source) {
  state.q[i] = value;
  syncJointControls(`${source}-${i}`);
  markSelected(-1);
  requestFk();
  requestGravity();
}

function setQ(q) {
  state.q = q.slice();
  syncJointControls();
  requestFk();
  requestGravity();
}

function setDegrees(on) {
  state.degrees = on;
  if (!state.summary) return;
  buildJointControls();
  renderSolutions();
}

// ---------- forward kinematics (one request in flight, the latest q wins) ----------

let fkBusy = false;
let fkAgain = false;

async function requestFk() {
  if (fkBusy) {
    fkAgain = true;
    return;
  }
  fkBusy = true;
  try {
    do {
      fkAgain = false;
      const answer = await api.forward({ robot: state.summary.id, base: state.base, tip: state.tip, q: state.q, frames: true });
      state.pose = answer;
      showPose(answer);
      viewer.setFrames(answer.frames);
      showError(null);
    } while (fkAgain);
  } catch (e) {
    showError(e);
  } finally {
    fkBusy = false;
  }
}

function fillMatrix(tbody, rows, idPrefix = null) {
  tbody.replaceChildren(
    ...rows.map((row, r) =>
      el(
        'tr',
        {},
        row.map((v, c) => {
          const td = el('td', { textContent: fmt(v), title: String(v) });
          if (idPrefix) td.id = `${idPrefix}-${r}-${c}`;
          return td;
        }),
      ),
    ),
  );
}

function showPose(answer) {
  fillMatrix($('pose-matrix').tBodies[0], answer.pose, 'pose');
  $('position').textContent = answer.position.map((v) => fmt(v)).join('  ');
  $('rpy').textContent = answer.rpy.map((v) => fmt(v)).join('  ');
  const q = answer.quaternion;
  $('quaternion').textContent = [q.w, q.x, q.y, q.z].map((v) => fmt(v)).join('  ');
  $('fk-warnings').hidden = fillList($('fk-warnings'), answer.warnings) === 0;
  showFrameReadout();
}

// ---------- gravity torques (one request in flight, the latest pose wins) ----------

/** How far a bar's scale reaches past its effort limit, so that a torque beyond it shows. */
const EFFORT_HEADROOM = 1.25;

const torqueUnit = (joint) => (joint.type === 'prismatic' ? 'N' : 'N·m');

/**
 * The joint's effort limit, or null when the URDF leaves it unbounded. An effort of 0 (what
 * many exporters write when they do not know it) counts as none, as the service reads it.
 */
function effortLimit(joint) {
  const effort = joint.limits && joint.limits.effort;
  return Number.isFinite(effort) && effort > 0 ? effort : null;
}

/** The robot and chain a request is for: an answer for another one is not shown. */
const chainKey = () => (state.summary ? JSON.stringify([state.summary.id, state.base, state.tip]) : '');

let gravityBusy = false;
let gravityAgain = false;

async function requestGravity() {
  if (gravityBusy) {
    gravityAgain = true;
    return;
  }
  gravityBusy = true;
  try {
    do {
      gravityAgain = false;
      if (!state.joints.length) {
        showTorques(null);
        continue;
      }
      const key = chainKey();
      try {
        const answer = await api.gravity({ robot: state.summary.id, base: state.base, tip: state.tip, q: state.q });
        // The robot or chain changed meanwhile: its own request follows.
        if (key === chainKey()) showTorques(answer);
      } catch (e) {
        if (key === chainKey()) showGravityError(e);
      }
    } while (gravityAgain);
  } finally {
    gravityBusy = false;
  }
}

function showGravityError(error) {
  state.gravity = null;
  $('torques').replaceChildren();
  $('dynamics-warnings').hidden = fillList($('dynamics-warnings'), []) === 0;
  $('dynamics-empty').hidden = true;
  showError(error, $('dynamics-error'));
}

/** One bar per chain joint from a /gravity answer; `null` for a chain without joints. */
function showTorques(answer) {
  state.gravity = answer;
  showError(null, $('dynamics-error'));
  const empty = $('dynamics-empty');
  const tau = (answer && answer.tau) || [];
  $('dynamics-warnings').hidden = fillList($('dynamics-warnings'), answer ? answer.warnings : []) === 0;
  empty.textContent = `${state.base} → ${state.tip} has no moving joints: there is no torque to show.`;
  empty.hidden = tau.length > 0;
  const largest = Math.max(0, ...tau.map(Math.abs));
  $('torques').replaceChildren(...tau.map((t, i) => torqueRow(answerJoint(answer, i), t, largest, i)));
}

/**
 * A joint's row: name, value, and a bar from the centre (zero) whose length is |τ| against
 * the joint's effort limit (ticks at ±limit), or against the chain's largest |τ| when the
 * joint has no limit. Beyond the limit the row is flagged `over-limit`.
 */
function torqueRow(joint, tau, largest, i) {
  const unit = torqueUnit(joint);
  const effort = effortLimit(joint);
  const magnitude = Math.abs(tau);
  const over = effort !== null && magnitude > effort;
  const scale = effort !== null ? Math.max(effort * EFFORT_HEADROOM, magnitude) : largest;
  // Percent of the track's width from its centre (half the track is the whole scale).
  const reach = (v) => (scale > 0 ? Math.min(50, (50 * v) / scale) : 0);
  const value = `${fmt(tau, 3)} ${unit}`;
  const bar = el('span', { className: `torque-bar ${tau < 0 ? 'negative' : 'positive'}` });
  bar.style.width = `${reach(magnitude)}%`;
  const track = el('span', { className: 'torque-track', attrs: { 'aria-hidden': 'true' } }, [
    el('span', { className: 'torque-zero' }),
    bar,
  ]);
  let limitText = joint.limits && joint.limits.effort === 0 ? 'no effort limit (0 in the URDF)' : 'no effort limit';
  let title = `${joint.name}: ${value} to hold this pose; no effort limit, the bar is scaled to the largest torque of the chain`;
  if (effort !== null) {
    for (const side of [-1, 1]) {
      const mark = el('span', { className: `effort-mark ${side < 0 ? 'lower' : 'upper'}` });
      mark.style.left = `${50 + side * reach(effort)}%`;
      track.append(mark);
    }
    const share = Math.round((100 * magnitude) / effort);
    limitText = `limit ±${Number(effort.toPrecision(4))} ${unit} · ${share} %`;
    title = over
      ? `${joint.name}: ${value} is beyond its effort limit of ±${effort} ${unit} (${share} %): the joint cannot hold this pose`
      : `${joint.name}: ${value} to hold this pose, ${share} % of its effort limit of ±${effort} ${unit}`;
  }
  return el('li', { className: `torque${over ? ' over-limit' : ''}`, title, dataset: { joint: joint.name, tau: String(tau) } }, [
    el('div', { className: 'torque-head' }, [
      el('span', { className: 'torque-name' }, [`q${i + 1} `, el('span', { className: 'name', textContent: joint.name })]),
      el('span', { className: 'torque-value', textContent: value }),
    ]),
    track,
    el('span', { className: 'torque-limit', textContent: over ? `over the ${limitText}` : limitText }),
  ]);
}

/** The IK target inputs, reset from the current pose (after a robot or chain change). */
function resetTargetInputs() {
  if (!state.pose) return;
  $('target-matrix').value = state.pose.pose.map((r) => r.map((v) => fmt(v, 6)).join(' ')).join('\n');
  ['target-x', 'target-y', 'target-z'].forEach((id, i) => ($(id).value = fmt(state.pose.position[i], 6)));
  ['target-roll', 'target-pitch', 'target-yaw'].forEach((id, i) => ($(id).value = fmt(state.pose.rpy[i], 6)));
}

// ---------- kinematic tree ----------

function buildTree() {
  const summary = state.summary;
  const chainNames = new Set(state.joints.map((j) => j.name));
  const childrenOf = new Map();
  for (const j of summary.joints) {
    if (!childrenOf.has(j.parent)) childrenOf.set(j.parent, []);
    childrenOf.get(j.parent).push(j);
  }
  const linkItem = (name, depth) => {
    const button = el('button', { type: 'button', textContent: name, dataset: { link: name } });
    button.setAttribute('aria-pressed', String(state.shownFrames.has(name)));
    button.addEventListener('click', () => toggleFrame(name, button));
    const li = el('li', {}, [button]);
    const children = childrenOf.get(name) || [];
    if (children.length && depth < 64) {
      const ul = el('ul');
      for (const j of children) {
        const item = linkItem(j.child, depth + 1);
        const label = el('span', {
          className: `joint-label${chainNames.has(j.name) ? ' chain' : ''}`,
          textContent: `${j.name} (${j.type}${j.mimic ? `, mimics ${j.mimic.joint}` : ''})`,
        });
        item.prepend(label);
        ul.appendChild(item);
      }
      li.appendChild(ul);
    }
    return li;
  };
  $('tree').replaceChildren(el('ul', {}, [linkItem(summary.root, 0)]));
}

function toggleFrame(link, button) {
  const on = !state.shownFrames.has(link);
  if (on) state.shownFrames.add(link);
  else state.shownFrames.delete(link);
  button.setAttribute('aria-pressed', String(on));
  viewer.toggleFrame(link, on);
  showFrameReadout();
}

function showFrameReadout() {
  const box = $('frame-readout');
  const last = [...state.shownFrames].pop();
  const frame = last && state.pose && (state.pose.frames || []).find((f) => f.link === last);
  if (!frame) {
    box.hidden = true;
    return;
  }
  box.hidden = false;
  $('frame-title').textContent = `Frame of ${frame.link} in ${state.base}`;
  fillMatrix($('frame-matrix').tBodies[0], frame.pose);
}

// ---------- inverse kinematics ----------

function readTarget() {
  const mode = document.querySelector('input[name=target-mode]:checked').value;
  if (mode === 'current') {
    if (!state.pose) throw new Error('No current pose yet.');
    return state.pose.pose;
  }
  if (mode === 'matrix') {
    const numbers = $('target-matrix').value.split(/[\s,;[\]]+/).filter(Boolean).map(Number);
    if (numbers.length !== 16 || numbers.some((v) => !Number.isFinite(v))) {
      throw new Error('The 4×4 target needs 16 numbers, row by row.');
    }
    return [0, 1, 2, 3].map((r) => numbers.slice(r * 4, r * 4 + 4));
  }
  const read = (id) => {
    const v = Number($(id).value);
    if ($(id).value.trim() === '' || !Number.isFinite(v)) throw new Error(`Enter a number for ${id.replace('target-', '')}.`);
    return v;
  };
  const position = ['target-x', 'target-y', 'target-z'].map(read);
  // A position alone leaves the orientation free (solved numerically): for arms with fewer
  // than six joints, or when only the point matters.
  if (mode === 'position') return { position };
  // A position and the direction a tool axis must point in (the roll about it free): five
  // conditions, so five-joint arms can meet it.
  if (mode === 'direction') {
    const axis = { x: [1, 0, 0], y: [0, 1, 0], z: [0, 0, 1] }[$('target-axis').value];
    return { position, direction: ['target-dx', 'target-dy', 'target-dz'].map(read), axis };
  }
  return { position, rpy: ['target-roll', 'target-pitch', 'target-yaw'].map(read) };
}

async function solveIk() {
  let target;
  try {
    target = readTarget();
  } catch (e) {
    showError(e);
    return;
  }
  setStatus('Solving…');
  try {
    const answer = await api.inverse({
      robot: state.summary.id,
      base: state.base,
      tip: state.tip,
      target,
      ...($('use-seed').checked ? { seed: state.q } : {}),
      limits: $('limits-mode').value,
      method: $('ik-method').value,
    });
    state.ik = answer;
    state.selected = -1;
    showError(null);
    renderSolutions();
    await updateGhosts();
    const n = answer.solutions.length;
    setStatus(`${n} solution${n === 1 ? '' : 's'} (${answer.family ?? answer.method})`);
  } catch (e) {
    state.ik = null;
    renderSolutions();
    viewer.clearGhosts();
    showError(e);
    setStatus('');
  }
}

const BRANCH_SYMBOLS = { positive: '+', negative: '−', no_flip: 'no flip' };

/** A branch (an object of label → value) as short text, e.g. "front + +"; "—" when absent. */
function branchText(branch) {
  if (!branch || typeof branch !== 'object') return '—';
  const values = Object.values(branch).map((v) => BRANCH_SYMBOLS[v] || String(v));
  return values.length ? values.join(' ') : '—';
}

function branchTitle(branch) {
  if (!branch || typeof branch !== 'object') return 'no branch';
  return Object.entries(branch)
    .map(([k, v]) => `${k} ${v}`)
    .join(', ');
}

/** Any value from the service as short text: "—" for nothing, entries for an object. */
function describe(value) {
  if (value === null || value === undefined || value === false) return '—';
  if (Array.isArray(value)) return value.map(describe).join(', ');
  if (typeof value === 'object') return branchTitle(value);
  return String(value);
}

/** The chain joint (summary entry) for an answer's column, by name, else by position. */
function answerJoint(answer, i) {
  const name = answer.joints && answer.joints[i];
  return state.joints.find((j) => j.name === name) || state.joints[i] || { name: name || `q${i + 1}`, type: 'revolute' };
}

function renderSolutions() {
  const table = $('solutions');
  const answer = state.ik;
  const thead = table.tHead;
  const tbody = table.tBodies[0];
  tbody.replaceChildren();
  const solutions = (answer && answer.solutions) || [];
  $('copy-ik-json').disabled = !solutions.length;
  $('copy-ik-matlab').disabled = !solutions.length;
  const missing = (answer && Array.isArray(answer.missing) && answer.missing) || [];
  $('ik-missing-list').replaceChildren(
    ...missing.map((m) => el('li', { textContent: `${branchText(m && m.branch)} (${branchTitle(m && m.branch)}): ${describe(m && m.reason)}` })),
  );
  $('ik-missing').hidden = missing.length === 0;
  if (!answer) {
    thead.replaceChildren();
    $('ik-summary').textContent = 'Press “Solve IK” to list every solution for the target.';
    return;
  }
  const details = answer.details || [];
  const dof = solutions.length ? solutions[0].length : (answer.joints || []).length;
  const joints = Array.from({ length: dof }, (_, i) => answerJoint(answer, i));
  const firstBranch = details.map((d) => d && d.branch).find((b) => b && typeof b === 'object');
  const branchKeys = firstBranch ? Object.keys(firstBranch) : [];
  const th = (textContent, title = '', text = false) =>
    el('th', { scope: 'col', textContent, title, className: text ? 'text' : '' });
  thead.replaceChildren(
    el('tr', {}, [
      th('#', '', true),
      ...joints.map((joint, i) => th(`q${i + 1}`, `${joint.name} (${unitOf(joint)})`)),
      th('branch', branchKeys.join(', '), true),
      th('limits', '', true),
      th('singular', '', true),
      th('residual', 'position (m), rotation (rad)'),
    ]),
  );
  const units = [...new Set(joints.map(unitOf))].join(', ');
  $('ik-summary').textContent = solutions.length
    ? `${solutions.length} solution${solutions.length === 1 ? '' : 's'}${branchKeys.length ? ` in branch order (${branchKeys.join(', then ')})` : ''}, joint values in ${units}. Select a row to pose the robot.`
    : `No solution: ${describe(answer.reason)}`;
  solutions.forEach((q, i) => {
    const d = details[i] || {};
    const swatch = el('span', { className: 'swatch' });
    swatch.style.background = PALETTE[i % PALETTE.length];
    const button = el('button', { type: 'button' }, [swatch, String(i + 1)]);
    button.setAttribute('aria-label', `Pose the robot in solution ${i + 1}`);
    const residual = d.residual || {};
    const worst = Math.max(residual.position_m ?? NaN, residual.rotation_rad ?? NaN);
    const limits = d.within_limits === undefined || d.within_limits === null ? null : !!d.within_limits;
    const tr = el('tr', { dataset: { index: String(i) } }, [
      el('td', { className: 'text' }, [button]),
      ...q.map((v, j) => el('td', { textContent: fmtJoint(joints[j], v), title: String(v) })),
      el('td', { className: 'text', textContent: branchText(d.branch), title: branchTitle(d.branch) }),
      el('td', {
        className: `text ${limits === null ? '' : limits ? 'yes' : 'no'}`,
        textContent: limits === null ? '—' : limits ? 'within' : 'outside',
        title: Array.isArray(d.outside_limits) && d.outside_limits.length ? `outside: ${d.outside_limits.join(', ')}` : '',
      }),
      el('td', { className: 'text', textContent: describe(d.singular) }),
      el('td', {
        textContent: Number.isFinite(worst) ? worst.toExponential(0) : '—',
        title: `${residual.position_m} m, ${residual.rotation_rad} rad`,
      }),
    ]);
    tr.addEventListener('click', () => chooseSolution(i));
    tbody.appendChild(tr);
  });
  // No solution: the closest configuration the numeric solver found, flagged as such.
  const closest = answer.least_squares;
  if (!solutions.length && closest && Array.isArray(closest.q)) {
    const residual = closest.residual || {};
    const button = el('button', { type: 'button', textContent: 'closest' });
    button.setAttribute('aria-label', 'Pose the robot in the closest configuration (not a solution)');
    const tr = el('tr', { className: 'closest', title: 'The least-squares best: not a solution' }, [
      el('td', { className: 'text' }, [button]),
      ...closest.q.map((v, j) => el('td', { textContent: fmtJoint(joints[j], v), title: String(v) })),
      el('td', { className: 'text', textContent: 'not a solution' }),
      el('td', { className: 'text yes', textContent: 'within' }),
      el('td', { className: 'text', textContent: '—' }),
      el('td', {
        textContent: [residual.position_m, residual.rotation_rad]
          .map((v, k) => (Number.isFinite(v) ? `${fmt(v, 4)} ${k ? 'rad' : 'm'}` : '—'))
          .join(', '),
        title: `${residual.position_m} m, ${residual.rotation_rad} rad`,
      }),
    ]);
    tr.addEventListener('click', () => setQ(closest.q));
    tbody.appendChild(tr);
    const said = $('ik-summary').textContent;
    $('ik-summary').textContent = `${said}${/[.!?]$/.test(said) ? '' : '.'} The closest configuration found is listed below; it misses the target.`;
  }
  markSelected(state.selected);
}

function markSelected(i) {
  state.selected = i;
  for (const tr of $('solutions').tBodies[0].rows) {
    const selected = Number(tr.dataset.index) === i;
    tr.classList.toggle('selected', selected);
    tr.setAttribute('aria-selected', String(selected));
  }
  viewer.highlightGhost(i);
}

function chooseSolution(i) {
  markSelected(i);
  setQ(state.ik.solutions[i]);
}

async function updateGhosts() {
  const answer = state.ik;
  if (!$('show-all').checked || !answer || !answer.solutions.length) {
    viewer.clearGhosts();
    return;
  }
  try {
    const batch = await api.forward({ robot: state.summary.id, base: state.base, tip: state.tip, qs: answer.solutions, frames: true });
    // Labels go at the elbow (the middle of the chain), where the solutions differ.
    const middle = state.joints[Math.floor((state.joints.length - 1) / 2)];
    viewer.setGhosts(batch.poses.map((p) => p.frames), middle ? middle.child : state.tip, state.selected);
  } catch (e) {
    showError(e);
  }
}

// ---------- copying (JSON, MATLAB) ----------

/** A number with every digit JavaScript has (it reads back to the same double). */
const full = (v) => String(v);
const matlabMatrix = (name, rows) => `${name} = [${rows.map((r) => r.map(full).join(' ')).join('; ')}];`;
const jsonRows = (rows) => `[\n${rows.map((r) => `  ${JSON.stringify(r)}`).join(',\n')}\n]`;

const COPIES = {
  'copy-pose-json': () => state.pose && jsonRows(state.pose.pose),
  'copy-pose-matlab': () => state.pose && matlabMatrix('T', state.pose.pose),
  'copy-ik-json': () =>
    state.ik && `{\n  "joints": ${JSON.stringify(state.ik.joints || [])},\n  "solutions": ${jsonRows(state.ik.solutions).replace(/\n/g, '\n  ')}\n}`,
  'copy-ik-matlab': () => state.ik && state.ik.solutions.length && matlabMatrix('Q', state.ik.solutions),
};

/**
 * Copies text to the clipboard: the asynchronous API where the page may use it, else a
 * selected textarea and the older copy command. Answers whether it worked, and how.
 */
async function writeClipboard(text) {
  if (navigator.clipboard && navigator.clipboard.writeText) {
    try {
      await navigator.clipboard.writeText(text);
      return { ok: true, via: 'clipboard' };
    } catch {
      // not allowed here (no focus, no permission): fall back
    }
  }
  const area = el('textarea', { value: text, readOnly: true, className: 'copy-buffer', id: 'copy-buffer' });
  area.setAttribute('aria-hidden', 'true');
  document.body.appendChild(area);
  area.select();
  let ok = false;
  try {
    ok = document.execCommand('copy');
  } catch {
    ok = false;
  }
  area.remove();
  return { ok, via: 'textarea' };
}

const copyTimers = new Map();

async function copy(button) {
  const text = COPIES[button.id]();
  if (!text) return;
  const { ok, via } = await writeClipboard(text);
  // The last copied text and how it went, for anyone who wants to check it (and the tests).
  document.body.dataset.copied = text;
  document.body.dataset.copiedBy = button.id;
  document.body.dataset.copiedVia = ok ? via : 'failed';
  if (!button.dataset.label) button.dataset.label = button.textContent;
  button.textContent = ok ? 'copied' : 'copy failed';
  button.classList.toggle('copied', ok);
  button.classList.toggle('copy-failed', !ok);
  $('copy-status').textContent = ok ? `${button.dataset.label} copied` : 'Copying failed';
  clearTimeout(copyTimers.get(button));
  copyTimers.set(
    button,
    setTimeout(() => {
      button.textContent = button.dataset.label;
      button.classList.remove('copied', 'copy-failed');
    }, 2500),
  );
}

// ---------- robots ----------

function fillSelect(select, options, value) {
  select.replaceChildren(...options.map(({ value: v, label }) => el('option', { value: v, textContent: label })));
  select.value = value;
}

async function refreshRobots(selectId) {
  state.robots = await api.listRobots();
  fillSelect(
    $('robot-select'),
    state.robots.map((r) => ({ value: r.id, label: r.builtin ? `${r.name} (built-in)` : `${r.name} · ${r.id.slice(0, 8)}` })),
    selectId,
  );
}

function tipLabel(link, tip) {
  if (!tip) return link;
  const notes = ['end link'];
  if (typeof tip.ik === 'string' && tip.ik) notes.push(`${tip.ik} IK`);
  return `${link} (${notes.join(', ')})`;
}

async function loadRobot(id) {
  setStatus('Loading…');
  const summary = await api.getRobot(id);
  state.summary = summary;
  const chain = summary.default_chain;
  state.base = chain ? chain.base : summary.root;
  state.tip = chain ? chain.tip : summary.root;
  state.shownFrames.clear();
  showRobotWarnings(summary);
  const tips = new Map((summary.candidate_tips || []).map((t) => [t.link, t]));
  const links = summary.links.map((l) => l.name);
  fillSelect($('base-select'), links.map((l) => ({ value: l, label: l })), state.base);
  fillSelect($('tip-select'), links.map((l) => ({ value: l, label: tipLabel(l, tips.get(l)) })), state.tip);
  await selectChain();
  setStatus(`${summary.name}: ${summary.links.length} links, ${summary.joints.length} joints`);
}

async function selectChain() {
  const joints = chainJoints(state.summary, state.base, state.tip);
  if (!joints) {
    showError(new Error(`${state.base} is not connected to ${state.tip} through the tree.`));
    return;
  }
  state.joints = joints;
  state.q = startPose(joints);
  state.ik = null;
  state.selected = -1;
  renderSolutions();
  buildJointControls();
  buildTree();
  requestGravity();
  try {
    const answer = await api.forward({ robot: state.summary.id, base: state.base, tip: state.tip, q: state.q, frames: true });
    state.pose = answer;
    showPose(answer);
    viewer.setRobot(state.summary, answer.frames);
    for (const link of state.shownFrames) viewer.toggleFrame(link, true);
    resetTargetInputs();
    showError(null);
  } catch (e) {
    showError(e);
  }
}

async function upload(file) {
  if (!file) return;
  setStatus(`Uploading ${file.name}…`);
  try {
    const text = await file.text();
    const summary = await api.uploadUrdf(text);
    await refreshRobots(summary.id);
    await loadRobot(summary.id);
    showError(null);
    setStatus(`Uploaded ${file.name}: ${summary.name} (${summary.id})`);
  } catch (e) {
    showError(e);
    setStatus(`Upload of ${file.name} failed`);
  }
}

// ---------- wiring ----------

$('robot-select').addEventListener('change', (e) => loadRobot(e.target.value).catch(showError));
$('base-select').addEventListener('change', (e) => {
  state.base = e.target.value;
  selectChain();
});
$('tip-select').addEventListener('change', (e) => {
  state.tip = e.target.value;
  selectChain();
});
$('urdf-file').addEventListener('change', (e) => {
  upload(e.target.files[0]);
  e.target.value = '';
});
$('zero-q').addEventListener('click', () => {
  markSelected(-1);
  setQ(state.joints.map((j) => {
    const limits = jointLimits(j);
    return limits ? Math.min(limits[1], Math.max(limits[0], 0)) : 0;
  }));
});
for (const radio of document.querySelectorAll('input[name=angle-unit]')) {
  radio.addEventListener('change', () => setDegrees($('unit-deg').checked));
}
for (const id of Object.keys(COPIES)) $(id).addEventListener('click', (e) => copy(e.currentTarget));
$('solve-ik').addEventListener('click', solveIk);
$('show-all').addEventListener('change', updateGhosts);
for (const radio of document.querySelectorAll('input[name=target-mode]')) {
  radio.addEventListener('change', () => {
    const mode = document.querySelector('input[name=target-mode]:checked').value;
    $('target-matrix-box').hidden = mode !== 'matrix';
    $('target-rpy-box').hidden = !['rpy', 'position', 'direction'].includes(mode);
    $('target-angles').hidden = mode !== 'rpy';
    $('target-direction').hidden = mode !== 'direction';
  });
}

// Drag and drop a URDF anywhere on the page.
let dragDepth = 0;
window.addEventListener('dragenter', (e) => {
  e.preventDefault();
  dragDepth += 1;
  $('drop-overlay').hidden = false;
});
window.addEventListener('dragleave', () => {
  dragDepth = Math.max(0, dragDepth - 1);
  if (dragDepth === 0) $('drop-overlay').hidden = true;
});
window.addEventListener('dragover', (e) => e.preventDefault());
window.addEventListener('drop', (e) => {
  e.preventDefault();
  dragDepth = 0;
  $('drop-overlay').hidden = true;
  upload(e.dataTransfer.files[0]);
});

(async () => {
  try {
    setDegrees($('unit-deg').checked);
    await refreshRobots('cobot');
    await loadRobot('cobot');
    document.body.dataset.ready = 'true';
  } catch (e) {
    showError(e);
  }
})();
