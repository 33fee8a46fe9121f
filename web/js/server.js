// "On the server": submit the spec to the job server (POST /api/jobs) and watch the job over its
// websocket (GET /api/jobs/{id}/stream). The message format is the server's contract, docs/stream.md:
// binary messages are the core's frames (the lattice first, then keyframes and deltas against the
// previous frame); text messages are JSON with a "type": state, columns, points, crack, status.
// A lost connection reconnects and catches up (the server sends the state and the points again).

import { decodeLattice, decodeFrame, frameKind, KIND_LATTICE } from './frames.js';
import init, { Lab, check_spec as checkSpec } from '../pkg/dlsm_wasm.js';

const JOBS_EVERY_MS = 3000;
const TOKEN_KEY = 'dlsm.token';

/** Headers with the token the user gave, if any (a server off loopback needs it for writes). */
export function authHeaders(extra = {}) {
  let token = '';
  try { token = sessionStorage.getItem(TOKEN_KEY) || ''; } catch (_) { /* private mode */ }
  return token ? { ...extra, authorization: `Bearer ${token}` } : extra;
}

export class ServerRuns {
  constructor(hooks) {
    this.h = hooks;
    this.available = false;
    this.sockets = new Map();
    // The token field: kept for this tab only (sessionStorage), sent with every API request.
    const input = typeof document !== 'undefined' ? document.getElementById('server-token') : null;
    if (input) {
      try { input.value = sessionStorage.getItem(TOKEN_KEY) || ''; } catch (_) { /* private mode */ }
      input.addEventListener('change', () => {
        try { sessionStorage.setItem(TOKEN_KEY, input.value.trim()); } catch (_) { /* private mode */ }
        this.listJobs();
      });
    }
  }

  async check() {
    let ok = false;
    try {
      const r = await fetch('/api/health', { cache: 'no-store' });
      ok = r.ok && (r.headers.get('content-type') || '').includes('json');
    } catch (_) {
      ok = false;
    }
    this.available = ok;
    this.h.onState(ok, ok
      ? 'Jobs on the server: open any of them to watch it live or replay it.'
      : 'No job server answers here (the page is served as static files): server runs are unavailable.');
    if (ok) {
      this.listJobs();
      clearInterval(this.timer);
      this.timer = setInterval(() => this.listJobs(), JOBS_EVERY_MS);
    }
  }

  async listJobs() {
    try {
      const r = await fetch('/api/jobs?limit=20', { cache: 'no-store', headers: authHeaders() });
      if (!r.ok) return;
      const body = await r.json();
      const jobs = Array.isArray(body) ? body : (body.jobs || body.items || []);
      this.h.onJobs(jobs.map((j) => ({ ...j, scenario: j.scenario || (j.spec && j.spec.scenario && j.spec.scenario.kind) })));
    } catch (_) { /* the list refreshes on the next tick */ }
  }

  /** Submit the run's spec; then watch the job. */
  async submit(run) {
    let r, body;
    try {
      r = await fetch('/api/jobs', { method: 'POST', headers: authHeaders({ 'content-type': 'application/json' }), body: JSON.stringify(run.spec) });
      body = await r.json().catch(() => ({}));
    } catch (e) {
      this.h.onError(run, `the server did not answer: ${e.message || e}`);
      return;
    }
    if (!r.ok) {
      const err = body.error;
      const text = typeof err === 'string' ? err : JSON.stringify(err || body);
      this.h.onError(run, `the server refused the job (${r.status}): ${text}`);
      return;
    }
    run.jobId = body.id;
    if (this.h.onJob) this.h.onJob(run);
    try { sessionStorage.setItem(`dlsm.job.${body.id}`, JSON.stringify(run.spec)); } catch (_) { /* private mode */ }
    this.listJobs();
    this.connect(run);
  }

  /** A job's spec as submitted (`GET /api/jobs/{id}`), or null where the server does not give it. */
  async jobSpec(id) {
    try {
      const r = await fetch(`/api/jobs/${encodeURIComponent(id)}`, { cache: 'no-store', headers: authHeaders() });
      if (!r.ok) return null;
      const job = await r.json();
      return job && job.spec && job.spec.scenario ? job.spec : null;
    } catch (_) {
      return null;
    }
  }

  /** A run that watches an existing job (running or finished). */
  watch(id, spec) {
    let known = spec;
    try { known = known || JSON.parse(sessionStorage.getItem(`dlsm.job.${id}`) || 'null'); } catch (_) { /* none */ }
    const run = this.h.newRun(known || { scenario: { kind: 'lining_test' }, material: { grade: 'job' }, particle_size_mm: '?', law: { kind: '' } });
    run.jobId = id;
    run.inferKind = !known;
    if (!known) run.label = `job ${String(id).slice(0, 8)}`;
    this.connect(run);
    return run;
  }

  /** Drop the run's connection (as a network failure would); it reconnects by itself. */
  drop(run) {
    const ws = run && this.sockets.get(run.id);
    if (ws) ws.close();
  }

  /** Stop watching a run (the job goes on on the server). */
  detach(run) {
    if (!run) return;
    run.detached = true;
    const ws = this.sockets.get(run.id);
    if (ws) ws.close();
  }

  connect(run) {
    const old = this.sockets.get(run.id);
    if (old) old.close();
    const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
    const ws = new WebSocket(`${proto}//${location.host}/api/jobs/${run.jobId}/stream`);
    ws.binaryType = 'arraybuffer';
    this.sockets.set(run.id, ws);
    run.wsFrames = run.wsFrames || 0;
    run.running = true;
    let finalSeen = false;
    ws.onmessage = (e) => {
      if (typeof e.data === 'string') {
        let m;
        try { m = JSON.parse(e.data); } catch (_) { return; }
        finalSeen = this.text(run, m) || finalSeen;
      } else {
        this.binary(run, e.data);
      }
    };
    ws.onclose = () => {
      this.sockets.delete(run.id);
      if (finalSeen || run.done || run.detached) return;
      // Lost: reconnect and catch up.
      run.reconnects = (run.reconnects || 0) + 1;
      setTimeout(() => { if (!run.done && !run.detached) this.connect(run); }, Math.min(5000, 500 * run.reconnects));
    };
  }

  text(run, m) {
    switch (m.type) {
      case 'state':
        if (m.job) { run.steps = m.job.step; run.progress = m.job.progress; }
        return false;
      case 'columns':
        run.columns = m.columns;
        if (run.inferKind) {
          // A job not submitted from this page: its curve columns tell the scenario.
          const c = m.columns;
          const kind = c.includes('cmod_mm') ? 'three_point_bending' : c.includes('sigma_h_MPa') ? 'lining_in_rock'
            : c.includes('axial_strain') ? 'uniaxial' : 'lining_test';
          run.kind = kind;
          run.spec = { ...run.spec, scenario: { kind } };
          this.h.onKind && this.h.onKind(run);
        }
        return false;
      case 'points': {
        const have = run.columns.length ? (run.data[run.columns[0]] || []).length : 0;
        const from = m.from || 0;
        m.rows.forEach((row, i) => {
          if (from + i < have) return; // already here (a reconnect replays the log)
          row.forEach((v, j) => (run.data[run.columns[j]] ||= []).push(v == null ? NaN : v));
        });
        this.h.onUpdate(run);
        return false;
      }
      case 'crack': {
        run.summary = run.summary || {};
        const seq = (run.summary.crack_sequence ||= []);
        if (!seq.some((c) => c.step === m.step && c.location === m.location)) seq.push({ location: m.location, stress_MPa: m.stress_MPa, step: m.step });
        return false;
      }
      case 'status': {
        run.steps = m.step;
        run.progress = m.progress;
        // Only the final status ends the run: a finished job's replay says "done" from its first
        // message on, while its frames are still coming.
        if (m.final) {
          run.running = false;
          this.finish(run, m);
          return true;
        }
        this.h.onUpdate(run);
        return false;
      }
      default:
        return false;
    }
  }

  binary(run, buf) {
    const kind = frameKind(buf);
    if (kind === KIND_LATTICE) {
      run.lattice = decodeLattice(buf);
      run.latest = null;
      Object.assign(run, this.markersFor(run.spec));
      this.h.onLattice(run);
      return;
    }
    let f;
    try {
      f = decodeFrame(buf, run.latest);
    } catch (e) {
      console.warn('frame skipped', e);
      return;
    }
    run.latest = f;
    run.wsFrames = (run.wsFrames || 0) + 1;
    run.frames.push(f);
    while (run.frames.length > 400) run.frames.splice(0, 2);
    this.h.onUpdate(run);
  }

  /** Supports, loads and gauges, and the names of the materials: built here from the spec when
   *  the lattice is small enough ({markers, materials}; null each where not: the view then
   *  draws no markers and tints the materials by index). */
  markersFor(spec) {
    try {
      const chk = JSON.parse(checkSpec(JSON.stringify(spec)));
      if (!chk.fits || chk.sites > 60000) return { markers: null, materials: null };
      const lab = new Lab(JSON.stringify(spec));
      const out = { markers: JSON.parse(lab.markers()), materials: JSON.parse(lab.materials()) };
      lab.free();
      return out;
    } catch (_) {
      return { markers: null, materials: null };
    }
  }

  async finish(run, m) {
    if (m.status === 'done') {
      try {
        const r = await fetch(`/api/jobs/${run.jobId}/summary`, { headers: authHeaders() });
        if (r.ok) run.summary = { ...(run.summary || {}), ...(await r.json()) };
      } catch (_) { /* keep what the stream gave */ }
    }
    if (!run.summary || !run.summary.status) run.summary = { ...(run.summary || {}), status: m.status, stop_reason: m.status, steps: m.step, error: m.error };
    if (m.status === 'failed' && !run.summary.error) run.summary.error = m.error;
    this.h.onDone(run);
  }
}

export { init };
