// Curves with uPlot (live run plus overlaid finished runs) and the small bond-law plot (Fig. 3).

import uPlot from '../node_modules/uplot/dist/uPlot.esm.js';

export const RUN_COLOURS = ['#4cc9f0', '#f8961e', '#90be6d', '#f94144', '#b892ff', '#f9c74f', '#43aa8b', '#ff70a6'];

/** What each scenario plots: two charts, each an x and a y column with axis labels. */
export const CHARTS = {
  three_point_bending: [
    { title: 'Load–CMOD', x: 'cmod_mm', y: 'load_kN', xl: 'CMOD (mm)', yl: 'load (kN)' },
    { title: 'Load–strain', x: 'gauge_strain', y: 'load_kN', xl: 'strain at the notch tip (µε)', yl: 'load (kN)', xs: 1e6 },
  ],
  lining_test: [
    { title: 'Pad stress vs broken bonds', x: 'broken_bonds', y: 'stress_MPa', xl: 'broken bonds', yl: 'pad stress (MPa)', events: true },
    { title: 'Load–displacement', x: 'load_point_displacement_mm', y: 'load_kN', xl: 'crown displacement (mm)', yl: 'load (kN)' },
  ],
  lining_in_rock: [
    { title: 'In-situ stress vs broken bonds', x: 'broken_bonds', y: 'stress_MPa', xl: 'broken bonds', yl: 'σ_v, in-situ stress (MPa)', events: true },
    { title: 'σ_h against σ_v (the slope is λ)', x: 'sigma_v_MPa', y: 'sigma_h_MPa', xl: 'σ_v, vertical in-situ stress (MPa)', yl: 'σ_h, horizontal (MPa)' },
  ],
  uniaxial: [
    { title: 'Stress–strain', x: 'axial_strain', y: 'stress_MPa', xl: 'axial strain (µε)', yl: 'stress (MPa)', xs: 1e6 },
    // Against the top face's travel, which only grows: the gauge's strain falls back where the
    // crack forms outside it, and a count sorted by it went 0 → 1 → 0.
    { title: 'Damage–displacement', x: 'load_point_displacement_mm', y: 'damage_dissipation_J', xl: 'top face displacement (mm)', yl: 'energy dissipated in damage (J)' },
  ],
};

/** (x, y) of a run for one chart, sorted by x (uPlot needs ascending x), with each point's step. */
export function series(run, def) {
  const xs = run.data[def.x] || [];
  const ys = run.data[def.y] || [];
  const st = run.data.step || [];
  const n = Math.min(xs.length, ys.length);
  const idx = [];
  for (let i = 0; i < n; i++) if (Number.isFinite(xs[i]) && Number.isFinite(ys[i])) idx.push(i);
  idx.sort((a, b) => xs[a] - xs[b] || a - b);
  const k = def.xs || 1;
  return { x: idx.map((i) => xs[i] * k), y: idx.map((i) => ys[i]), step: idx.map((i) => st[i]) };
}

const AXIS = { stroke: '#8ba0b5', grid: { stroke: '#1f2c3a', width: 1 }, ticks: { stroke: '#233244', width: 1 } };

/** One chart: the runs' curves overlaid; `onHover(step|null)` when the cursor moves over the live run. */
export class Chart {
  constructor(el, onHover) {
    this.el = el;
    this.onHover = onHover;
    this.plot = null;
    this.key = '';
    this.def = null;
    this.runs = [];
    this.events = [];
    new ResizeObserver(() => {
      if (this.plot) this.plot.setSize(this.size());
    }).observe(el);
  }

  size() {
    return { width: Math.max(200, this.el.clientWidth), height: 220 };
  }

  /** Show `runs` (the first is the live one) for chart definition `def`. */
  update(def, runs, events = []) {
    this.def = def;
    this.runs = runs;
    this.events = events;
    const key = def.title + '|' + runs.map((r) => r.id + r.colour).join(',');
    const tables = runs.map((r) => series(r, def));
    this.tables = tables;
    const data = tables.length ? uPlot.join(tables.map((t) => [t.x, t.y])) : [[]];
    if (key !== this.key || !this.plot) {
      this.key = key;
      if (this.plot) this.plot.destroy();
      const self = this;
      this.plot = new uPlot({
        ...this.size(),
        legend: { show: true, live: true },
        cursor: { drag: { x: true, y: true, uni: 40 }, points: { size: 7 } },
        scales: { x: { time: false } },
        axes: [
          { ...AXIS, label: def.xl, labelSize: 18, size: 36 },
          { ...AXIS, label: def.yl, labelSize: 18, size: 52 },
        ],
        series: [
          { label: def.xl, value: (u, v) => (v == null ? '–' : fmt(v)) },
          ...runs.map((r, i) => ({
            label: r.label,
            stroke: r.colour,
            width: i === 0 ? 2.2 : 1.6,
            spanGaps: true,
            points: { show: false },
            value: (u, v) => (v == null ? '–' : fmt(v)),
          })),
        ],
        hooks: {
          setCursor: [(u) => self.cursorMoved(u)],
          draw: [(u) => self.drawEvents(u)],
        },
      }, data, this.el);
    } else {
      this.plot.setData(data);
    }
  }

  cursorMoved(u) {
    const i = u.cursor.idx;
    const t = this.tables && this.tables[0];
    if (i == null || !t || !t.x.length) { this.onHover(null); return; }
    const xv = u.data[0][i];
    // Nearest point of the live run by x.
    let lo = 0, hi = t.x.length - 1;
    while (lo < hi) { const m = (lo + hi) >> 1; if (t.x[m] < xv) lo = m + 1; else hi = m; }
    if (lo > 0 && Math.abs(t.x[lo - 1] - xv) < Math.abs(t.x[lo] - xv)) lo--;
    this.onHover(t.step[lo]);
  }

  /** Crack events (linings): a marker on the live curve where each location first cracked, and a
   *  numbered label beside it. The four locations of a lining often crack within a fraction of a
   *  percent of the same stress, so the labels are placed one by one where they overlap none
   *  placed before (see `placeLabels`); `this.eventLabels` keeps their boxes (CSS px of the
   *  chart's canvas) for the tests. */
  drawEvents(u) {
    this.eventLabels = [];
    if (!this.def || !this.def.events || !this.events.length || !this.runs.length) return;
    const run = this.runs[0];
    const ctx = u.ctx;
    const st = run.data.step || [];
    const dpr = devicePixelRatio || 1;
    const font = 11;
    ctx.save();
    ctx.font = `${font * dpr}px system-ui, sans-serif`;
    const marks = [];
    this.events.forEach((ev, n) => {
      let best = -1;
      for (let i = 0; i < st.length; i++) if (st[i] <= ev.step) best = i;
      if (best < 0) return;
      const xv = run.data[this.def.x][best] * (this.def.xs || 1);
      const text = `${n + 1} ${ev.location}`;
      marks.push({
        text,
        x: u.valToPos(xv, 'x', true) / dpr,
        y: u.valToPos(ev.stress_MPa, 'y', true) / dpr,
        w: ctx.measureText(text).width / dpr + 6,
        h: font + 4,
      });
    });
    const b = u.bbox;
    const area = { left: b.left / dpr, top: b.top / dpr, right: (b.left + b.width) / dpr, bottom: (b.top + b.height) / dpr };
    const boxes = placeLabels(marks, area);
    ctx.scale(dpr, dpr);
    ctx.font = `${font}px system-ui, sans-serif`;
    ctx.textAlign = 'left'; // uPlot leaves its axes' alignment on the context
    ctx.textBaseline = 'middle';
    marks.forEach((m, i) => {
      const r = boxes[i];
      ctx.fillStyle = '#f9c74f';
      ctx.beginPath();
      ctx.arc(m.x, m.y, 4, 0, 2 * Math.PI);
      ctx.fill();
      // A label moved off its marker keeps a thin leader line to it.
      const cx = Math.max(r.x, Math.min(m.x, r.x + r.w)), cy = Math.max(r.y, Math.min(m.y, r.y + r.h));
      if (Math.hypot(cx - m.x, cy - m.y) > 8) {
        ctx.strokeStyle = 'rgba(249, 199, 79, 0.6)';
        ctx.lineWidth = 1;
        ctx.beginPath();
        ctx.moveTo(m.x, m.y);
        ctx.lineTo(cx, cy);
        ctx.stroke();
      }
      ctx.fillStyle = 'rgba(11, 17, 24, 0.85)';
      ctx.fillRect(r.x, r.y, r.w, r.h);
      ctx.fillStyle = '#f9c74f';
      ctx.fillText(m.text, r.x + 3, r.y + r.h / 2);
    });
    ctx.restore();
    this.eventLabels = marks.map((m, i) => ({ text: m.text, ...boxes[i] }));
  }
}

const overlaps = (a, b) => a.x < b.x + b.w && b.x < a.x + a.w && a.y < b.y + b.h && b.y < a.y + a.h;

/**
 * Boxes {x, y, w, h} for labels {x, y (the marker), w, h}, in order, none overlapping another or
 * covering a marker: each takes the first free spot beside its marker, trying above-right first
 * and then rows of one label's height further up, then below-right and down, then the same on the
 * left. A cluster of events at nearly the same stress so reads as a short ladder in crack order.
 * Spots inside the plot area come first; a label with none free there takes one outside.
 */
export function placeLabels(marks, area) {
  const placed = [];
  const dots = marks.map((m) => ({ x: m.x - 4, y: m.y - 4, w: 8, h: 8 }));
  const inside = (r) => r.x >= area.left && r.x + r.w <= area.right && r.y >= area.top && r.y + r.h <= area.bottom;
  for (const m of marks) {
    const gap = 2, dx = 6;
    const right = m.x + dx, left = m.x - dx - m.w;
    const up = m.y - dx - m.h, down = m.y + dx;
    const rows = (x, y, dir) => Array.from({ length: 12 }, (_, k) => [x, y + dir * k * (m.h + gap)]);
    const spots = [...rows(right, up, -1), ...rows(right, down, 1), ...rows(left, up, -1), ...rows(left, down, 1)];
    const boxes = spots.map(([x, y]) => ({ x, y, w: m.w, h: m.h }));
    const free = (r) => !placed.some((p) => overlaps(p, r)) && !dots.some((d) => overlaps(d, r));
    const box = boxes.find((r) => inside(r) && free(r)) || boxes.find((r) => !placed.some((p) => overlaps(p, r))) || boxes[0];
    placed.push(box);
  }
  return placed;
}

export function fmt(v) {
  if (v === 0) return '0';
  const a = Math.abs(v);
  if (a >= 1000 || a < 0.01) return v.toExponential(2);
  return v.toPrecision(4);
}

/**
 * The bond law of Fig. 3 for the current sliders: normal force over its peak against the bond's
 * deformation. Quasi-brittle: linear to δ1 u', linear to β at δ2 u', linear to zero at u'.
 * Brittle: linear to u', then nothing.
 */
export function drawLaw(canvas, p) {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth || 300, h = canvas.clientHeight || 150;
  canvas.width = w * dpr;
  canvas.height = h * dpr;
  const ctx = canvas.getContext('2d');
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, w, h);
  const L = 38, R = 10, T = 12, B = 28;
  const pw = w - L - R, ph = h - T - B;
  let pts, marks;
  if (p.brittle) {
    const u = p.u_ultimate_mm;
    pts = [[0, 0], [u, 1], [u, 0], [1.25 * u, 0]];
    marks = [[u, "u′"]];
  } else {
    const u = p.u_ultimate_mm, u1 = p.delta1 * u, u2 = p.delta2 * u;
    pts = [[0, 0], [u1, 1], [u2, p.beta], [u, 0], [1.1 * u, 0]];
    marks = [[u1, 'δ₁u′'], [u2, 'δ₂u′'], [u, 'u′']];
  }
  const xmax = pts[pts.length - 1][0];
  const X = (x) => L + (x / xmax) * pw, Y = (y) => T + (1 - y / 1.1) * ph;
  ctx.strokeStyle = '#233244';
  ctx.lineWidth = 1;
  ctx.beginPath();
  ctx.moveTo(L, T); ctx.lineTo(L, T + ph); ctx.lineTo(L + pw, T + ph);
  ctx.stroke();
  ctx.fillStyle = '#8ba0b5';
  ctx.font = '11px system-ui, sans-serif';
  ctx.fillText('F / F*', 2, T + 8);
  ctx.fillText('1', L - 12, Y(1) + 4);
  ctx.fillText('u (mm)', L + pw - 38, h - 4);
  ctx.setLineDash([3, 3]);
  for (const [x, label] of marks) {
    ctx.strokeStyle = '#35506b';
    ctx.beginPath();
    ctx.moveTo(X(x), T + ph); ctx.lineTo(X(x), T);
    ctx.stroke();
    ctx.fillText(label, X(x) - 10, T + ph + 12);
  }
  ctx.setLineDash([]);
  // Fill the area under the curve: the energy a bond dissipates.
  ctx.beginPath();
  ctx.moveTo(X(0), Y(0));
  for (const [x, y] of pts) ctx.lineTo(X(x), Y(y));
  ctx.lineTo(X(xmax), Y(0));
  ctx.fillStyle = 'rgba(76, 201, 240, 0.12)';
  ctx.fill();
  ctx.beginPath();
  pts.forEach(([x, y], i) => (i ? ctx.lineTo(X(x), Y(y)) : ctx.moveTo(X(x), Y(y))));
  ctx.strokeStyle = '#4cc9f0';
  ctx.lineWidth = 2;
  ctx.stroke();
  ctx.fillStyle = '#8ba0b5';
  ctx.textAlign = 'right';
  ctx.fillText(`u′ = ${fmt(p.u_ultimate_mm)} mm`, L + pw, T + 8);
  ctx.textAlign = 'left';
}
