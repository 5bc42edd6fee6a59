// The dashboard: pick or upload a robot, move its joints, solve IK and plot every solution.
// It talks to the service through the public API only (see api.js).

import * as api from './api.js';
import { PALETTE, Viewer } from './viewer.js';

const COURSE_Q = [0.5, 1, -0.8, 0.2, -0.4, 0.6];
const MOVING = new Set(['revolute', 'continuous', 'prismatic']);

const $ = (id) => document.getElementById(id);
const fmt = (v, digits = 4) => {
  const s = v.toFixed(digits);
  return s === `-${(0).toFixed(digits)}` ? (0).toFixed(digits) : s;
};

const state = {
  robots: [],
  summary: null,
  base: null,
  tip: null,
  joints: [], // chain joints (summary entries), base to tip
  q: [],
  pose: null, // last FK answer
  ik: null, // last IK answer
  selected: -1,
  shownFrames: new Set(),
};

const viewer = new Viewer($('viewport'));

// ---------- status and errors ----------

function setStatus(text) {
  $('status').textContent = text;
}

function showError(error) {
  const box = $('error');
  if (!error) {
    box.hidden = true;
    box.textContent = '';
    return;
  }
  const problem = error.problem;
  box.textContent = problem ? `${problem.title || 'Error'} (${problem.status}): ${problem.detail}` : String(error.message || error);
  box.hidden = false;
}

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

function jointRange(joint) {
  const l = joint.limits;
  if (l && l.lower !== null && l.upper !== null) return [l.lower, l.upper];
  return joint.type === 'prismatic' ? [-1, 1] : [-Math.PI, Math.PI];
}

function buildJointControls() {
  const box = $('joints');
  box.replaceChildren();
  state.joints.forEach((joint, i) => {
    const [min, max] = jointRange(joint);
    const row = document.createElement('div');
    row.className = 'joint';
    const unit = joint.type === 'prismatic' ? 'm' : 'rad';
    row.innerHTML = `
      <label for="q-${i}">q${i + 1} ${joint.name} <span class="type">(${joint.type}, ${unit})</span></label>
      <input type="range" id="q-${i}" min="${min}" max="${max}" step="0.0001">
      <input type="number" id="qn-${i}" min="${min}" max="${max}" step="0.0001" aria-label="q${i + 1} ${joint.name} value">`;
    box.appendChild(row);
    const slider = row.querySelector('input[type=range]');
    const number = row.querySelector('input[type=number]');
    slider.addEventListener('input', () => setJoint(i, Number(slider.value), 'slider'));
    number.addEventListener('change', () => {
      const v = Number(number.value);
      if (Number.isFinite(v)) setJoint(i, v, 'number');
    });
  });
  $('chain-label').textContent = state.joints.length
    ? `${state.base} → ${state.tip}: ${state.joints.length} joint${state.joints.length === 1 ? '' : 's'}`
    : `${state.base} → ${state.tip}: no moving joints`;
  syncJointControls();
}

function syncJointControls(skip = null) {
  state.q.forEach((v, i) => {
    if (skip !== `slider-${i}`) $(`q-${i}`).value = String(v);
    if (skip !== `number-${i}`) $(`qn-${i}`).value = fmt(v);
  });
}

function setJoint(i, value, source) {
  state.q[i] = value;
  syncJointControls(`${source}-${i}`);
  markSelected(-1);
  requestFk();
}

function setQ(q) {
  state.q = q.slice();
  syncJointControls();
  requestFk();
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

function fillMatrix(tbody, rows) {
  tbody.replaceChildren();
  rows.forEach((row, r) => {
    const tr = document.createElement('tr');
    row.forEach((v, c) => {
      const td = document.createElement('td');
      td.id = tbody.closest('table').id === 'pose-matrix' ? `pose-${r}-${c}` : '';
      td.textContent = fmt(v);
      td.title = String(v);
      tr.appendChild(td);
    });
    tbody.appendChild(tr);
  });
}

function showPose(answer) {
  fillMatrix($('pose-matrix').tBodies[0], answer.pose);
  $('position').textContent = answer.position.map((v) => fmt(v)).join('  ');
  $('rpy').textContent = answer.rpy.map((v) => fmt(v)).join('  ');
  const q = answer.quaternion;
  $('quaternion').textContent = [q.w, q.x, q.y, q.z].map((v) => fmt(v)).join('  ');
  showFrameReadout();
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
    const li = document.createElement('li');
    const button = document.createElement('button');
    button.type = 'button';
    button.textContent = name;
    button.dataset.link = name;
    button.setAttribute('aria-pressed', String(state.shownFrames.has(name)));
    button.addEventListener('click', () => toggleFrame(name, button));
    li.appendChild(button);
    const children = childrenOf.get(name) || [];
    if (children.length && depth < 64) {
      const ul = document.createElement('ul');
      for (const j of children) {
        const item = linkItem(j.child, depth + 1);
        const label = document.createElement('span');
        label.className = `joint-label${chainNames.has(j.name) ? ' chain' : ''}`;
        label.textContent = `${j.name} (${j.type}${j.mimic ? `, mimics ${j.mimic.joint}` : ''})`;
        item.prepend(label);
        ul.appendChild(item);
      }
      li.appendChild(ul);
    }
    return li;
  };
  const root = document.createElement('ul');
  root.appendChild(linkItem(summary.root, 0));
  $('tree').replaceChildren(root);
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
  const frame = last && state.pose && state.pose.frames.find((f) => f.link === last);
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
  return {
    position: ['target-x', 'target-y', 'target-z'].map(read),
    rpy: ['target-roll', 'target-pitch', 'target-yaw'].map(read),
  };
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
    });
    state.ik = answer;
    state.selected = -1;
    showError(null);
    renderSolutions();
    await updateGhosts();
    setStatus(`${answer.solutions.length} solution${answer.solutions.length === 1 ? '' : 's'} (${answer.family})`);
  } catch (e) {
    state.ik = null;
    renderSolutions();
    viewer.clearGhosts();
    showError(e);
    setStatus('');
  }
}

const sign = (branch) => (branch === 'positive' ? '+' : '−');

function renderSolutions() {
  const table = $('solutions');
  const answer = state.ik;
  const thead = table.tHead;
  const tbody = table.tBodies[0];
  tbody.replaceChildren();
  if (!answer) {
    thead.replaceChildren();
    $('ik-summary').textContent = 'Press “Solve IK” to list every solution for the target.';
    return;
  }
  const jointHeads = answer.joints.map((name, i) => `<th scope="col" title="${name}">q${i + 1}</th>`).join('');
  thead.innerHTML = `<tr><th scope="col" class="text">#</th>${jointHeads}<th scope="col" class="text" title="shoulder, wrist, elbow">branch</th><th scope="col" class="text">limits</th><th scope="col" class="text">singular</th><th scope="col" title="position (m), rotation (rad)">residual</th></tr>`;
  $('ik-summary').textContent = answer.solutions.length
    ? `${answer.solutions.length} solutions in the course's order: shoulder front/back, then wrist +/−, then elbow +/−. Select a row to pose the robot.`
    : `No solution: ${answer.reason}`;
  answer.solutions.forEach((q, i) => {
    const d = answer.details[i];
    const tr = document.createElement('tr');
    tr.dataset.index = String(i);
    const color = PALETTE[i % PALETTE.length];
    tr.innerHTML =
      `<td class="text"><button type="button" aria-label="Pose the robot in solution ${i + 1}"><span class="swatch" style="background:${color}"></span>${i + 1}</button></td>` +
      q.map((v) => `<td>${fmt(v)}</td>`).join('') +
      `<td class="text" title="shoulder ${d.branch.shoulder}, wrist ${d.branch.wrist}, elbow ${d.branch.elbow}">${d.branch.shoulder} ${sign(d.branch.wrist)} ${sign(d.branch.elbow)}</td>` +
      `<td class="text ${d.within_limits ? 'yes' : 'no'}">${d.within_limits ? 'within' : 'outside'}</td>` +
      `<td class="text">${d.singular || '—'}</td>` +
      `<td title="${d.residual.position_m} m, ${d.residual.rotation_rad} rad">${Math.max(d.residual.position_m, d.residual.rotation_rad).toExponential(0)}</td>`;
    tr.addEventListener('click', () => chooseSolution(i));
    tbody.appendChild(tr);
  });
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

// ---------- robots ----------

function fillSelect(select, options, value) {
  select.replaceChildren(
    ...options.map(({ value: v, label }) => {
      const option = document.createElement('option');
      option.value = v;
      option.textContent = label;
      return option;
    }),
  );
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

async function loadRobot(id) {
  setStatus('Loading…');
  const summary = await api.getRobot(id);
  state.summary = summary;
  const chain = summary.default_chain;
  state.base = chain ? chain.base : summary.root;
  state.tip = chain ? chain.tip : summary.root;
  state.shownFrames.clear();
  const tips = new Set(summary.candidate_tips.map((t) => t.link));
  const links = summary.links.map((l) => l.name);
  fillSelect($('base-select'), links.map((l) => ({ value: l, label: l })), state.base);
  fillSelect($('tip-select'), links.map((l) => ({ value: l, label: tips.has(l) ? `${l} (end link)` : l })), state.tip);
  await selectChain(true);
  setStatus(`${summary.name}: ${summary.links.length} links, ${summary.joints.length} joints`);
}

async function selectChain(fresh) {
  const joints = chainJoints(state.summary, state.base, state.tip);
  if (!joints) {
    showError(new Error(`${state.base} is not connected to ${state.tip} through the tree.`));
    return;
  }
  state.joints = joints;
  const defaults = joints.map((j) => {
    const [min, max] = jointRange(j);
    return Math.min(max, Math.max(min, 0));
  });
  state.q = state.summary.id === 'cobot' && joints.length === 6 && fresh ? COURSE_Q.slice() : defaults;
  state.ik = null;
  renderSolutions();
  buildJointControls();
  buildTree();
  try {
    const answer = await api.forward({ robot: state.summary.id, base: state.base, tip: state.tip, q: state.q, frames: true });
    state.pose = answer;
    showPose(answer);
    viewer.setRobot(state.summary, answer.frames);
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
  selectChain(false);
});
$('tip-select').addEventListener('change', (e) => {
  state.tip = e.target.value;
  selectChain(false);
});
$('urdf-file').addEventListener('change', (e) => {
  upload(e.target.files[0]);
  e.target.value = '';
});
$('zero-q').addEventListener('click', () => setQ(state.joints.map(() => 0)));
$('solve-ik').addEventListener('click', solveIk);
$('show-all').addEventListener('change', updateGhosts);
for (const radio of document.querySelectorAll('input[name=target-mode]')) {
  radio.addEventListener('change', () => {
    const mode = document.querySelector('input[name=target-mode]:checked').value;
    $('target-matrix-box').hidden = mode !== 'matrix';
    $('target-rpy-box').hidden = mode !== 'rpy';
    if (state.pose && mode === 'matrix' && !$('target-matrix').value) {
      $('target-matrix').value = state.pose.pose.map((r) => r.map((v) => fmt(v, 6)).join(' ')).join('\n');
    }
    if (state.pose && mode === 'rpy' && !$('target-x').value) {
      ['target-x', 'target-y', 'target-z'].forEach((id, i) => ($(id).value = fmt(state.pose.position[i], 6)));
      ['target-roll', 'target-pitch', 'target-yaw'].forEach((id, i) => ($(id).value = fmt(state.pose.rpy[i], 6)));
    }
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
    await refreshRobots('cobot');
    await loadRobot('cobot');
    document.body.dataset.ready = 'true';
  } catch (e) {
    showError(e);
  }
})();
