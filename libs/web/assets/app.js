// The page of `afm web` (docs/web.md): the JSON API and the server-sent events of the same
// server, no other origin, no library. The live image uses the colour map and the levelling of
// the project's PNG figures (libs/scan/src/image_png.cpp "gwyddion", libs/scan/src/image.cpp
// PlaneLevel), computed in the same order on the same doubles, so a screenshot of the canvas
// equals the figure of the lines received so far.
'use strict';

const S = {
  mode: 'read-only', user: null, csrf: null, instrument: '',
  jobs: new Map(),       // job_id -> job JSON of /api/jobs
  order: [],             // job ids, first seen first
  current: null,         // the job shown
  pinned: false,         // chosen by the user (or ?job=): not switched to a new running job
  image: null,           // {job_id, lines, pixels, rows: Map(line -> {trace, retrace})}
  profileLine: null,     // the line shown in the profile (null: the last one received)
  resultShown: null,
};
const $ = (id) => document.getElementById(id);

// ---- the colour map and levelling of image_png.cpp ----------------------------------------------
const GWYDDION = [[0.0, 0.0, 0.0, 0.0], [0.25, 0.30, 0.12, 0.04], [0.5, 0.75, 0.38, 0.10], [0.75, 0.98, 0.75, 0.38], [1.0, 1.0, 1.0, 1.0]];
function colour(t) {
  const s = GWYDDION;
  t = Number.isFinite(t) ? Math.min(1, Math.max(0, t)) : 0;
  let k = 0;
  while (k + 2 < s.length && t > s[k + 1][0]) ++k;
  const u = (t - s[k][0]) / (s[k + 1][0] - s[k][0]);
  const ch = (a, b) => Math.round(255.0 * (a + u * (b - a)));
  return [ch(s[k][1], s[k + 1][1]), ch(s[k][2], s[k + 1][2]), ch(s[k][3], s[k + 1][3])];
}
// PlaneLevel (libs/scan/src/image.cpp) over the received rows: z - (a + b i + c r) by least squares.
function planeLevel(rows, nx) {
  let s1 = 0, si = 0, sr = 0, sii = 0, srr = 0, sir = 0, sz = 0, siz = 0, srz = 0;
  for (const [r, row] of rows) {
    for (let i = 0; i < nx; ++i) {
      const z = row[i] === null ? NaN : row[i];
      s1 += 1; si += i; sr += r; sii += i * i; srr += r * r; sir += i * r; sz += z; siz += i * z; srz += r * z;
    }
  }
  const A = [[s1, si, sr], [si, sii, sir], [sr, sir, srr]];
  const B = [sz, siz, srz];
  const det3 = (M) => M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) - M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
                      M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0]);
  const D = det3(A);
  const coef = [sz / Math.max(1.0, s1), 0, 0];
  const nrows = rows.length;
  if (Math.abs(D) > 1e-30 * Math.max(1.0, Math.abs(s1 * sii * srr))) {
    for (let k = 0; k < 3; ++k) {
      const M = [[0, 0, 0], [0, 0, 0], [0, 0, 0]];
      for (let a = 0; a < 3; ++a) for (let b = 0; b < 3; ++b) M[a][b] = (b === k) ? B[a] : A[a][b];
      coef[k] = det3(M) / D;
    }
  } else if (nrows === 1 || nx === 1) {
    coef[0] = sz / s1;
  }
  const out = new Map();
  for (const [r, row] of rows) {
    const lv = new Array(nx);
    for (let i = 0; i < nx; ++i) lv[i] = (row[i] === null ? NaN : row[i]) - (coef[0] + coef[1] * i + coef[2] * r);
    out.set(r, lv);
  }
  return out;
}

// ---- drawing ------------------------------------------------------------------------------------
const PENDING = [40, 60, 110];  // a line not received yet (blue: no colour of the map)
function drawImage() {
  const c = $('image'), g = c.getContext('2d');
  const W = c.width, H = c.height;
  const im = S.image;
  g.fillStyle = `rgb(${PENDING.join(',')})`;
  g.fillRect(0, 0, W, H);
  if (!im || im.rows.size === 0) { $('zrange').textContent = '-'; return; }
  const nx = im.pixels, ny = im.lines;
  const rows = [...im.rows.entries()].sort((a, b) => a[0] - b[0]).map(([r, v]) => [r, v.trace]);
  const lv = planeLevel(rows, nx);
  let lo = 1e300, hi = -1e300;
  for (const row of lv.values()) for (const v of row) if (Number.isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  if (lo > hi) { lo = 0; hi = 0; }
  const span = hi - lo;
  const data = g.createImageData(W, H);
  const px = data.data;
  for (let y = 0; y < H; ++y) {
    const r = Math.min(ny - 1, Math.floor(y * ny / H));
    const row = lv.get(r);
    for (let x = 0; x < W; ++x) {
      const o = (y * W + x) * 4;
      let rgb = PENDING;
      if (row) {
        const i = Math.min(nx - 1, Math.floor(x * nx / W));
        const v = row[i];
        rgb = colour(Number.isFinite(v) ? (span > 0 ? (v - lo) / span : 0.5) : 0.0);
      }
      px[o] = rgb[0]; px[o + 1] = rgb[1]; px[o + 2] = rgb[2]; px[o + 3] = 255;
    }
  }
  g.putImageData(data, 0, 0);
  $('zrange').textContent = `${(span * 1e9).toFixed(1)} nm from black to white`;
}

function drawProfile() {
  const c = $('profile'), g = c.getContext('2d');
  const W = c.width, H = c.height, m = 30;
  g.fillStyle = '#fff';
  g.fillRect(0, 0, W, H);
  const im = S.image;
  if (!im || im.rows.size === 0) { $('profile-line').textContent = '-'; return; }
  let line = S.profileLine;
  if (line === null || !im.rows.has(line)) line = Math.max(...im.rows.keys());
  const row = im.rows.get(line);
  $('profile-line').textContent = `${line} of ${im.lines}`;
  const series = [[row.trace, '#c0392b'], [row.retrace, '#2471a3']];
  let lo = Infinity, hi = -Infinity;
  for (const [z] of series) for (const v of z) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  if (!(hi > lo)) { hi = lo + 1e-9; }
  g.strokeStyle = '#999'; g.strokeRect(m, 8, W - m - 8, H - m - 8);
  g.fillStyle = '#333'; g.font = '10px sans-serif';
  g.fillText(`${((hi - lo) * 1e9).toFixed(1)} nm`, 2, 16);
  g.fillText('0', 2, H - m);
  g.fillStyle = '#c0392b'; g.fillText('trace', W - 90, 20);
  g.fillStyle = '#2471a3'; g.fillText('retrace', W - 50, 20);
  for (const [z, col] of series) {
    g.strokeStyle = col; g.beginPath();
    let started = false;
    z.forEach((v, i) => {
      if (v === null) { started = false; return; }
      const x = m + (W - m - 8) * (z.length > 1 ? i / (z.length - 1) : 0.5);
      const y = (H - m) - (H - m - 8) * (v - lo) / (hi - lo);
      if (started) g.lineTo(x, y); else { g.moveTo(x, y); started = true; }
    });
    g.stroke();
  }
}

// ---- the API ------------------------------------------------------------------------------------
async function api(method, path, body) {
  const opt = { method, headers: {}, credentials: 'same-origin' };
  if (body !== undefined) { opt.headers['Content-Type'] = 'application/json'; opt.body = JSON.stringify(body); }
  if (method !== 'GET' && S.csrf) opt.headers['X-CSRF-Token'] = S.csrf;
  const r = await fetch(path, opt);
  let j = null;
  try { j = await r.json(); } catch (e) { j = null; }
  if (!r.ok) throw new Error(j && j.error ? `${j.code}: ${j.error}` : `HTTP ${r.status}`);
  return j;
}
function say(text) { $('message').textContent = text; }

function jobProgressText(j) {
  if (!j) return 'no job yet';
  // "N lines shown": the lines drawn in the canvas now (tests wait for this text).
  const got = S.image && S.image.job_id === j.job_id ? S.image.rows.size : 0;
  if (j.state === 'scanning' && j.lines > 0)
    return `scanning: line ${j.line} of ${j.lines} (${Math.round((j.progress || 0) * 100)} %, ETA ${j.eta_s >= 0 ? Math.round(j.eta_s) + ' s' : '?'}), ${got} lines shown`;
  return `${j.state}${j.reason ? ': ' + j.reason : ''}${got ? `, ${got} lines shown` : ''}`;
}

function renderJobs() {
  const tb = $('jobs').querySelector('tbody');
  tb.replaceChildren();
  for (const id of [...S.order].reverse()) {
    const j = S.jobs.get(id);
    const tr = document.createElement('tr');
    if (id === S.current) tr.className = 'current';
    const td = (t) => { const e = document.createElement('td'); e.textContent = t; tr.appendChild(e); return e; };
    td(id); td(j.state || '?');
    td(j.state === 'scanning' && j.lines > 0 ? `${j.line}/${j.lines}` : j.progress >= 0 ? `${Math.round(j.progress * 100)} %` : '');
    const act = td('');
    if (S.user && ['queued', 'engaging', 'scanning'].includes(j.state)) {
      const b = document.createElement('button');
      b.textContent = 'cancel';
      b.onclick = (ev) => { ev.stopPropagation(); cancelJob(id); };
      act.appendChild(b);
    }
    tr.onclick = () => { S.pinned = true; selectJob(id); };
    tb.appendChild(tr);
  }
  const j = S.jobs.get(S.current);
  $('job-id').textContent = S.current || '(none)';
  $('job-state').textContent = j ? j.state : '';
  $('progress').textContent = jobProgressText(j);
}

function renderServices(st) {
  const ul = $('instruments');
  ul.replaceChildren();
  for (const ins of st.instruments) {
    const li = document.createElement('li');
    const svc = st.services.filter((s) => s.instrument === ins.name).map((s) => `${s.service} ${s.state}`).join(', ');
    li.textContent = `${ins.name}${ins.name === S.instrument ? ' (this view)' : ''}: ${svc}`;
    ul.appendChild(li);
  }
  if (st.instruments.length === 0) { const li = document.createElement('li'); li.textContent = 'no heartbeat heard'; ul.appendChild(li); }
}

function noteJob(j) {
  if (!j || !j.job_id) return;
  if (!S.jobs.has(j.job_id)) S.order.push(j.job_id);
  S.jobs.set(j.job_id, Object.assign(S.jobs.get(j.job_id) || {}, j));
}

async function loadState() {
  const st = await api('GET', '/api/state');
  S.mode = st.mode; S.user = st.user; S.instrument = st.instrument;
  $('instrument').textContent = st.instrument;
  $('mode').textContent = st.mode;
  for (const j of st.jobs) noteJob(j);
  if (S.mode !== 'read-only' && S.user && !S.csrf) {
    try { S.csrf = (await api('GET', '/api/session')).csrf; } catch (e) { S.user = null; }
  }
  $('login').hidden = S.mode === 'read-only' || !!S.user;
  $('whoami').hidden = !S.user;
  $('user').textContent = S.user || '';
  $('submit').hidden = !S.user;
  renderServices(st);
  if (!S.pinned) autoSelect();
  renderJobs();
}

function autoSelect() {
  const active = [...S.order].reverse().find((id) => ['scanning', 'engaging', 'retracting'].includes(S.jobs.get(id).state));
  const pick = active || S.current || S.order[S.order.length - 1] || null;
  if (pick && pick !== S.current) selectJob(pick);
}

async function selectJob(id) {
  S.current = id;
  S.image = null;
  S.profileLine = null;
  S.resultShown = null;
  $('result').hidden = true;
  drawImage(); drawProfile(); renderJobs();
  try {
    const l = await api('GET', `/api/jobs/${encodeURIComponent(id)}/lines`);
    if (S.current !== id) return;
    const im = S.image && S.image.job_id === id ? S.image : { job_id: id, lines: l.lines, pixels: l.pixels, rows: new Map() };
    im.lines = l.lines || im.lines; im.pixels = l.pixels || im.pixels;
    for (const r of l.rows) im.rows.set(r.line, { trace: r.trace, retrace: r.retrace });
    S.image = im.lines > 0 ? im : null;
  } catch (e) { say(e.message); }
  drawImage(); drawProfile(); renderJobs();
  const j = S.jobs.get(id);
  if (j && ['done', 'failed', 'cancelled'].includes(j.state)) showResult(id);
}

async function showResult(id) {
  if (S.resultShown === id) return;
  S.resultShown = id;
  let r;
  try { r = await api('GET', `/api/jobs/${encodeURIComponent(id)}/result`); } catch (e) { S.resultShown = null; say(e.message); return; }
  if (S.current !== id) return;
  const imgs = $('result-images');
  imgs.replaceChildren();
  for (const f of r.files.filter((f) => /_height\.png$/.test(f.name))) {
    const img = document.createElement('img');
    img.src = f.url; img.alt = f.name; img.title = f.name;
    imgs.appendChild(img);
  }
  const files = $('result-files');
  files.replaceChildren();
  for (const f of r.files) {
    const a = document.createElement('a');
    a.href = f.url; a.textContent = f.name; a.download = f.name;
    files.appendChild(a); files.appendChild(document.createTextNode(' '));
  }
  $('summary').textContent = r.summary ? JSON.stringify(r.summary, null, 1) : `(${r.state}${r.reason ? ': ' + r.reason : ''})`;
  $('result').hidden = false;
}

function onLine(d) {
  noteJob({ job_id: d.job_id, lines_received: d.received });
  if (S.current !== d.job_id) {
    if (S.pinned) return;
    selectJob(d.job_id);
    return;
  }
  if (!S.image) S.image = { job_id: d.job_id, lines: d.lines, pixels: d.pixels, rows: new Map() };
  S.image.rows.set(d.line, { trace: d.trace, retrace: d.retrace });
  drawImage(); drawProfile(); renderJobs();
}

function onStatus(j) {
  noteJob(j);
  if (!S.pinned && (!S.current || (['scanning', 'engaging'].includes(j.state) && S.current !== j.job_id &&
      !['scanning', 'engaging'].includes((S.jobs.get(S.current) || {}).state)))) { selectJob(j.job_id); return; }
  if (j.job_id === S.current && ['done', 'failed', 'cancelled'].includes(j.state)) showResult(j.job_id);
  renderJobs();
}

function connectEvents() {
  const es = new EventSource('/api/events');
  es.onopen = () => { $('conn').textContent = 'live'; };
  es.onerror = () => { $('conn').textContent = 'reconnecting'; };
  es.addEventListener('line', (e) => onLine(JSON.parse(e.data)));
  es.addEventListener('status', (e) => onStatus(JSON.parse(e.data)));
  es.addEventListener('result', (e) => { const d = JSON.parse(e.data); if (d.job_id === S.current) { S.resultShown = null; showResult(d.job_id); } });
  es.addEventListener('reset', () => { loadState(); if (S.current) selectJob(S.current); });
  let last = 0;
  es.addEventListener('heartbeat', () => { const now = Date.now(); if (now - last > 2000) { last = now; loadState().catch(() => {}); } });
}

async function cancelJob(id) {
  try { const r = await api('DELETE', `/api/jobs/${encodeURIComponent(id)}`); say(`${id}: ${r.state}`); } catch (e) { say(e.message); }
}

function setUp() {
  $('login').addEventListener('submit', async (ev) => {
    ev.preventDefault();
    try {
      const r = await api('POST', '/api/login', { user: $('login-user').value, password: $('login-password').value });
      S.csrf = r.csrf; $('login-password').value = ''; say(`logged in as ${r.user}`);
      await loadState();
    } catch (e) { say(e.message); }
  });
  $('logout').addEventListener('click', async () => {
    try { await api('POST', '/api/logout', {}); } catch (e) { say(e.message); }
    S.csrf = null; S.user = null; await loadState();
  });
  $('job-file').addEventListener('change', async () => {
    const f = $('job-file').files[0];
    if (f) $('job-json').value = await f.text();
  });
  $('submit-form').addEventListener('submit', async (ev) => {
    ev.preventDefault();
    let job;
    try { job = JSON.parse($('job-json').value); } catch (e) { say(`the job is not JSON: ${e.message}`); return; }
    const body = { job };
    if ($('job-new-id').value) body.id = $('job-new-id').value;
    try { const r = await api('POST', '/api/jobs', body); say(`accepted ${r.job_id} (queue position ${r.queue_position})`); S.pinned = false; }
    catch (e) { say(e.message); }
  });
  $('job-json').value = JSON.stringify({
    schema: 'afm-job/1', profile: 'thesis-rig', sample: { builtin: 'si_steps_530', phase_um: -0.5 },
    scan: { size_um: 2, lines: 32, pixels: 32, speed_um_s: 10, angle_deg: 0 }, setpoint: { psd_V: 0.1 },
    engage: { start_gap_nm: 200, speed_um_s: 2, settle_s: 0.05 }, controller: { name: 'i', params: { ki: 700 } }, seed: 3,
  }, null, 1);
  $('image').addEventListener('click', (ev) => {
    if (!S.image) return;
    const rect = $('image').getBoundingClientRect();
    S.profileLine = Math.min(S.image.lines - 1, Math.floor((ev.clientY - rect.top) * S.image.lines / rect.height));
    drawProfile();
  });
  const q = new URLSearchParams(location.search);
  if (q.get('job')) { S.pinned = true; S.current = null; selectJob(q.get('job')); }
  drawImage(); drawProfile();
  loadState().catch((e) => say(e.message));
  connectEvents();
}

document.addEventListener('DOMContentLoaded', setUp);
