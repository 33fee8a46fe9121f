// The specimen view: bonds coloured by damage over the deformed shape, with supports, loads and
// measuring points drawn on an overlay. WebGL draws the bonds (smooth for 100k+ bonds); Canvas2D
// takes over where WebGL is missing. Zoom with the wheel, pan by dragging, double-click to fit.
// Intact bonds take their material's tint (the lining against the rock, aggregates against the
// mortar); a softening or broken bond takes its damage colour whatever its material.

export const COLOURS = {
  background: [0.055, 0.075, 0.105],
  intact: [0.42, 0.55, 0.70],
  softStart: [1.0, 0.80, 0.25],
  softEnd: [1.0, 0.45, 0.10],
  broken: [0.93, 0.13, 0.25],
};

const css = (c, a = 1) => `rgba(${Math.round(c[0] * 255)},${Math.round(c[1] * 255)},${Math.round(c[2] * 255)},${a})`;
/** Intact bonds by material name (the core's names, `Lab.materials()`): muted, and far from the
 *  damage colours so that a crack stays the brightest thing in the view. */
export const MATERIAL_TINTS = {
  concrete: COLOURS.intact,
  mortar: COLOURS.intact,
  aggregate: [0.70, 0.67, 0.56],
  bearing: [0.60, 0.64, 0.70],
  rock: [0.52, 0.44, 0.36],
};
/** Materials of a name the view does not know, by index (0 is always the concrete or mortar). */
const SPARE_TINTS = [COLOURS.intact, [0.55, 0.66, 0.52], [0.62, 0.52, 0.66], [0.52, 0.44, 0.36]];

/** The tint of material `i` of a lattice whose materials are `names` (null: names unknown). */
export function materialTint(names, i) {
  const name = names && names[i];
  return MATERIAL_TINTS[name] || SPARE_TINTS[i % SPARE_TINTS.length];
}

export const CSS_COLOURS = {
  intact: css(COLOURS.intact),
  soft: css(COLOURS.softEnd),
  broken: css(COLOURS.broken),
};

const VS = `
attribute vec2 a_pos;
attribute vec2 a_disp;
attribute float a_dmg;
attribute float a_vis;
attribute vec3 a_tint;
uniform vec2 u_scale;
uniform vec2 u_offset;
uniform float u_mag;
varying float v_dmg;
varying float v_vis;
varying vec3 v_tint;
void main() {
  vec2 p = a_pos + u_mag * a_disp;
  vec2 c = p * u_scale + u_offset;
  v_dmg = a_dmg;
  v_vis = a_vis;
  v_tint = a_tint;
  // Broken bonds in front, then softening, then intact.
  float z = a_dmg > 0.999 ? -0.5 : (a_dmg > 0.0 ? -0.25 : 0.0);
  gl_Position = vec4(c, z, 1.0);
}`;

const FS = `
precision mediump float;
varying float v_dmg;
varying float v_vis;
varying vec3 v_tint;
uniform vec3 u_soft0;
uniform vec3 u_soft1;
uniform vec3 u_broken;
uniform float u_showIntact;
void main() {
  if (v_vis < 0.5) discard;
  vec3 c;
  if (v_dmg > 0.999) c = u_broken;
  else if (v_dmg > 0.0) c = mix(u_soft0, u_soft1, v_dmg);
  else { if (u_showIntact < 0.5) discard; c = v_tint; }
  gl_FragColor = vec4(c, 1.0);
}`;

export class SpecimenView {
  constructor(canvas, overlay, { forceCanvas2d = false } = {}) {
    this.canvas = canvas;
    this.overlay = overlay;
    this.octx = overlay.getContext('2d');
    this.lattice = null;
    this.frame = null;
    this.markers = null;
    this.magnification = 100;
    this.showIntact = true;
    this.zoom = 1;
    this.pan = [0, 0];
    this.dirty = true;
    this.gl = forceCanvas2d ? null : canvas.getContext('webgl', { preserveDrawingBuffer: true, antialias: true });
    if (this.gl) {
      try { this.initGl(); } catch (e) { console.warn('WebGL failed, using Canvas2D', e); this.gl = null; }
    }
    if (!this.gl) {
      // A canvas that asked for WebGL cannot give 2D; swap in a fresh one.
      if (!forceCanvas2d) {
        const c = document.createElement('canvas');
        for (const name of ['class', 'id', 'role', 'aria-label']) {
          if (canvas.hasAttribute(name)) c.setAttribute(name, canvas.getAttribute(name));
        }
        canvas.replaceWith(c);
        this.canvas = c;
      }
      this.ctx = this.canvas.getContext('2d');
    }
    this.renderer = this.gl ? 'WebGL' : 'Canvas2D';
    this.installInteraction();
    const loop = () => { if (this.dirty) this.draw(); requestAnimationFrame(loop); };
    requestAnimationFrame(loop);
  }

  initGl() {
    const gl = this.gl;
    const sh = (type, src) => {
      const s = gl.createShader(type);
      gl.shaderSource(s, src);
      gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
      return s;
    };
    const p = gl.createProgram();
    gl.attachShader(p, sh(gl.VERTEX_SHADER, VS));
    gl.attachShader(p, sh(gl.FRAGMENT_SHADER, FS));
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
    this.prog = p;
    this.loc = {
      pos: gl.getAttribLocation(p, 'a_pos'),
      disp: gl.getAttribLocation(p, 'a_disp'),
      dmg: gl.getAttribLocation(p, 'a_dmg'),
      vis: gl.getAttribLocation(p, 'a_vis'),
      tint: gl.getAttribLocation(p, 'a_tint'),
      scale: gl.getUniformLocation(p, 'u_scale'),
      offset: gl.getUniformLocation(p, 'u_offset'),
      mag: gl.getUniformLocation(p, 'u_mag'),
      soft0: gl.getUniformLocation(p, 'u_soft0'),
      soft1: gl.getUniformLocation(p, 'u_soft1'),
      broken: gl.getUniformLocation(p, 'u_broken'),
      showIntact: gl.getUniformLocation(p, 'u_showIntact'),
    };
    this.buf = { pos: gl.createBuffer(), disp: gl.createBuffer(), dmg: gl.createBuffer(), vis: gl.createBuffer(), tint: gl.createBuffer() };
  }

  /** A new specimen: the decoded lattice, the markers of its run and the names of its materials
   *  (`Lab.materials()`; null where unknown: the tints then go by material index). */
  setLattice(lattice, markers, materials = null) {
    this.lattice = lattice;
    this.markers = markers;
    this.materials = materials;
    this.frame = null;
    const nb = lattice.bonds;
    this.vPos = new Float32Array(4 * nb);
    this.vDisp = new Float32Array(4 * nb);
    this.vDmg = new Uint8Array(2 * nb);
    this.vVis = new Uint8Array(2 * nb).fill(1);
    const { x, y, a, b } = lattice;
    for (let k = 0; k < nb; k++) {
      const i = a[k], j = b[k];
      this.vPos[4 * k] = x[i]; this.vPos[4 * k + 1] = y[i];
      this.vPos[4 * k + 2] = x[j]; this.vPos[4 * k + 3] = y[j];
    }
    this.setTints();
    if (this.gl) {
      const gl = this.gl;
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buf.pos);
      gl.bufferData(gl.ARRAY_BUFFER, this.vPos, gl.STATIC_DRAW);
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buf.disp);
      gl.bufferData(gl.ARRAY_BUFFER, this.vDisp, gl.DYNAMIC_DRAW);
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buf.dmg);
      gl.bufferData(gl.ARRAY_BUFFER, this.vDmg, gl.DYNAMIC_DRAW);
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buf.vis);
      gl.bufferData(gl.ARRAY_BUFFER, this.vVis, gl.DYNAMIC_DRAW);
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buf.tint);
      gl.bufferData(gl.ARRAY_BUFFER, this.vTint, gl.STATIC_DRAW);
    }
    this.fit();
  }

  /** Each bond's material: a bond between two materials (the lining's outer face against the
   *  rock, an aggregate's rim) counts as the lower index, the concrete or mortar side. Fills
   *  `bondMaterial` (per bond) and `vTint` (RGB bytes per vertex, for WebGL). */
  setTints() {
    const { a, b, material, bonds: nb } = this.lattice;
    this.bondMaterial = new Uint8Array(nb);
    this.vTint = new Uint8Array(6 * nb);
    const used = new Set();
    for (let k = 0; k < nb; k++) {
      const m = material ? Math.min(material[a[k]], material[b[k]]) : 0;
      this.bondMaterial[k] = m;
      used.add(m);
      const c = materialTint(this.materials, m);
      for (let v = 0; v < 2; v++) for (let q = 0; q < 3; q++) this.vTint[6 * k + 3 * v + q] = Math.round(255 * c[q]);
    }
    this.usedMaterials = [...used].sort((p, q) => p - q);
  }

  /** The legend's intact entries: [label, css colour] per material the bonds use. One material
   *  is plain "intact"; several are named (e.g. "concrete", "rock"). */
  materialLegend() {
    const used = this.usedMaterials || [0];
    if (used.length < 2) return [['intact', css(materialTint(this.materials, used[0] || 0))]];
    return used.map((m) => [(this.materials && this.materials[m]) || `material ${m}`, css(materialTint(this.materials, m))]);
  }

  /** Show a decoded frame ({damage, disp}). */
  setFrame(frame) {
    if (!this.lattice || !frame || frame.damage.length !== this.lattice.bonds) return;
    this.frame = frame;
    const nb = this.lattice.bonds;
    const { a, b } = this.lattice;
    const d = frame.damage;
    for (let k = 0; k < nb; k++) { this.vDmg[2 * k] = d[k]; this.vDmg[2 * k + 1] = d[k]; }
    const u = frame.disp;
    if (u) {
      for (let k = 0; k < nb; k++) {
        const i = a[k], j = b[k];
        this.vDisp[4 * k] = u[2 * i]; this.vDisp[4 * k + 1] = u[2 * i + 1];
        this.vDisp[4 * k + 2] = u[2 * j]; this.vDisp[4 * k + 3] = u[2 * j + 1];
      }
    } else {
      this.vDisp.fill(0);
    }
    if (this.gl) {
      const gl = this.gl;
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buf.disp);
      gl.bufferSubData(gl.ARRAY_BUFFER, 0, this.vDisp);
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buf.dmg);
      gl.bufferSubData(gl.ARRAY_BUFFER, 0, this.vDmg);
    }
    this.updateVisibility();
    this.dirty = true;
  }

  /** Broken bonds stretched far beyond a particle spacing (loose fragments, magnified) are hidden
   *  so that they do not streak across the view; cracks stay as short red bonds. */
  updateVisibility() {
    if (!this.lattice) return;
    const nb = this.lattice.bonds, P = this.vPos, U = this.vDisp, D = this.vDmg, V = this.vVis, m = this.magnification;
    const lim2 = (2.5 * this.lattice.particleSize) ** 2;
    for (let k = 0; k < nb; k++) {
      let vis = 1;
      if (D[2 * k] === 255) {
        const i = 4 * k;
        const dx = P[i + 2] + m * U[i + 2] - P[i] - m * U[i];
        const dy = P[i + 3] + m * U[i + 3] - P[i + 1] - m * U[i + 1];
        if (dx * dx + dy * dy > lim2) vis = 0;
      }
      V[2 * k] = vis; V[2 * k + 1] = vis;
    }
    if (this.gl) {
      const gl = this.gl;
      gl.bindBuffer(gl.ARRAY_BUFFER, this.buf.vis);
      gl.bufferSubData(gl.ARRAY_BUFFER, 0, this.vVis);
    }
  }

  setMagnification(m) { this.magnification = m; this.updateVisibility(); this.dirty = true; }
  setShowIntact(v) { this.showIntact = v; this.dirty = true; }

  fit() { this.zoom = 1; this.pan = [0, 0]; this.dirty = true; }

  /** mm → CSS pixels of the canvas. */
  transform() {
    const w = this.canvas.clientWidth || 1, h = this.canvas.clientHeight || 1;
    if (!this.lattice) return { s: 1, ox: 0, oy: 0, w, h };
    const [x0, y0, x1, y1] = this.lattice.bbox;
    const pad = 0.08;
    const s0 = Math.min(w * (1 - 2 * pad) / Math.max(x1 - x0, 1e-9), h * (1 - 2 * pad) / Math.max(y1 - y0, 1e-9));
    const s = s0 * this.zoom;
    const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
    return { s, ox: w / 2 - cx * s + this.pan[0], oy: h / 2 + cy * s + this.pan[1], w, h };
  }

  toScreen(t, x, y) { return [t.ox + x * t.s, t.oy - y * t.s]; }

  installInteraction() {
    const el = this.overlay;
    let drag = null;
    el.addEventListener('wheel', (e) => {
      e.preventDefault();
      const r = el.getBoundingClientRect();
      const mx = e.clientX - r.left, my = e.clientY - r.top;
      const t = this.transform();
      const f = Math.exp(-e.deltaY * 0.0015);
      const nz = Math.min(200, Math.max(0.2, this.zoom * f));
      const k = nz / this.zoom;
      // Keep the point under the cursor fixed.
      this.pan[0] = mx - t.w / 2 - k * (mx - t.w / 2 - this.pan[0]);
      this.pan[1] = my - t.h / 2 - k * (my - t.h / 2 - this.pan[1]);
      this.zoom = nz;
      this.dirty = true;
    }, { passive: false });
    el.addEventListener('pointerdown', (e) => { drag = [e.clientX, e.clientY]; el.setPointerCapture(e.pointerId); });
    el.addEventListener('pointermove', (e) => {
      if (!drag) return;
      this.pan[0] += e.clientX - drag[0];
      this.pan[1] += e.clientY - drag[1];
      drag = [e.clientX, e.clientY];
      this.dirty = true;
    });
    el.addEventListener('pointerup', () => { drag = null; });
    el.addEventListener('dblclick', () => this.fit());
    new ResizeObserver(() => { this.dirty = true; }).observe(this.canvas.parentElement);
  }

  resize() {
    const dpr = window.devicePixelRatio || 1;
    for (const c of [this.canvas, this.overlay]) {
      const w = Math.round(c.clientWidth * dpr), h = Math.round(c.clientHeight * dpr);
      if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
    }
    return dpr;
  }

  draw() {
    this.dirty = false;
    const dpr = this.resize();
    const t = this.transform();
    if (this.gl) this.drawGl(t); else this.draw2d(t, dpr);
    this.drawOverlay(t, dpr);
  }

  drawGl(t) {
    const gl = this.gl, L = this.loc;
    gl.viewport(0, 0, this.canvas.width, this.canvas.height);
    const bg = COLOURS.background;
    gl.clearColor(bg[0], bg[1], bg[2], 1);
    gl.clearDepth(1);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LEQUAL);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    if (!this.lattice) return;
    gl.useProgram(this.prog);
    // CSS px → clip space.
    gl.uniform2f(L.scale, (2 * t.s) / t.w, (2 * t.s) / t.h);
    gl.uniform2f(L.offset, (2 * t.ox) / t.w - 1, 1 - (2 * t.oy) / t.h);
    gl.uniform1f(L.mag, this.magnification);
    gl.uniform3fv(L.soft0, COLOURS.softStart);
    gl.uniform3fv(L.soft1, COLOURS.softEnd);
    gl.uniform3fv(L.broken, COLOURS.broken);
    gl.uniform1f(L.showIntact, this.showIntact ? 1 : 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.buf.pos);
    gl.enableVertexAttribArray(L.pos);
    gl.vertexAttribPointer(L.pos, 2, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.buf.disp);
    gl.enableVertexAttribArray(L.disp);
    gl.vertexAttribPointer(L.disp, 2, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.buf.dmg);
    gl.enableVertexAttribArray(L.dmg);
    gl.vertexAttribPointer(L.dmg, 1, gl.UNSIGNED_BYTE, true, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.buf.vis);
    gl.enableVertexAttribArray(L.vis);
    gl.vertexAttribPointer(L.vis, 1, gl.UNSIGNED_BYTE, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.buf.tint);
    gl.enableVertexAttribArray(L.tint);
    gl.vertexAttribPointer(L.tint, 3, gl.UNSIGNED_BYTE, true, 0, 0);
    gl.drawArrays(gl.LINES, 0, 2 * this.lattice.bonds);
  }

  draw2d(t, dpr) {
    const ctx = this.ctx;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = css(COLOURS.background);
    ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
    if (!this.lattice) return;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    const nb = this.lattice.bonds, P = this.vPos, U = this.vDisp, D = this.vDmg, m = this.magnification;
    const M = this.bondMaterial;
    const path = (test) => {
      ctx.beginPath();
      for (let k = 0; k < nb; k++) {
        if (!test(D[2 * k], M[k]) || !this.vVis[2 * k]) continue;
        const i = 4 * k;
        ctx.moveTo(t.ox + (P[i] + m * U[i]) * t.s, t.oy - (P[i + 1] + m * U[i + 1]) * t.s);
        ctx.lineTo(t.ox + (P[i + 2] + m * U[i + 2]) * t.s, t.oy - (P[i + 3] + m * U[i + 3]) * t.s);
      }
      ctx.stroke();
    };
    ctx.lineWidth = 1;
    if (this.showIntact) {
      for (const mat of this.usedMaterials) {
        ctx.strokeStyle = css(materialTint(this.materials, mat));
        path((q, m) => q === 0 && m === mat);
      }
    }
    ctx.strokeStyle = css(COLOURS.softEnd); path((q) => q > 0 && q < 255);
    ctx.lineWidth = 1.5;
    ctx.strokeStyle = css(COLOURS.broken); path((q) => q === 255);
  }

  /** Position of a particle on screen, displaced as drawn. */
  particleAt(t, p) {
    const u = this.frame && this.frame.disp;
    const m = this.magnification;
    const x = p.x_mm + (u ? m * u[2 * p.particle] : 0);
    const y = p.y_mm + (u ? m * u[2 * p.particle + 1] : 0);
    return this.toScreen(t, x, y);
  }

  drawOverlay(t, dpr) {
    const ctx = this.octx;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, this.overlay.width, this.overlay.height);
    if (!this.markers || !this.lattice) return;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    const mk = this.markers;
    const sz = Math.max(5, Math.min(12, this.lattice.particleSize * t.s * 0.8));
    // Supports: fixed = hatched triangles, rollers = triangles on a circle. Thin out dense rows.
    const every = (list) => Math.max(1, Math.ceil(list.length / 40));
    ctx.lineWidth = 1.5;
    ctx.strokeStyle = '#e6edf3';
    ctx.fillStyle = 'rgba(230,237,243,0.25)';
    const tri = (x, y, dir) => {
      // dir: direction the support pushes from (0,-1) = below
      const [dx, dy] = dir;
      const bx = x - dx * sz * 1.6, by = y - dy * sz * 1.6;
      const px = -dy, py = dx;
      ctx.beginPath();
      ctx.moveTo(x, y);
      ctx.lineTo(bx + px * sz, by + py * sz);
      ctx.lineTo(bx - px * sz, by - py * sz);
      ctx.closePath();
      ctx.fill();
      ctx.stroke();
    };
    const centre = [(this.lattice.bbox[0] + this.lattice.bbox[2]) / 2, (this.lattice.bbox[1] + this.lattice.bbox[3]) / 2];
    const outward = (p, axis) => {
      // Screen direction from the specimen toward the support side.
      // (screen y points down: a support below the specimen has its base below the particle)
      if (axis === 1) return p.y_mm < centre[1] ? [0, -1] : [0, 1];
      return p.x_mm < centre[0] ? [1, 0] : [-1, 0];
    };
    mk.fixed.forEach((p, i) => {
      if (i % every(mk.fixed)) return;
      const [x, y] = this.particleAt(t, p);
      tri(x, y, outward(p, 1));
    });
    mk.rollers.forEach(([p, axis], i) => {
      if (i % every(mk.rollers)) return;
      const [x, y] = this.particleAt(t, p);
      const d = outward(p, axis);
      tri(x, y, d);
      ctx.beginPath();
      ctx.arc(x - d[0] * sz * 2.1, y - d[1] * sz * 2.1, sz * 0.35, 0, 2 * Math.PI);
      ctx.stroke();
    });
    // Loads: arrows along the loading direction (screen y is flipped).
    ctx.strokeStyle = '#4cc9f0';
    ctx.fillStyle = '#4cc9f0';
    ctx.lineWidth = 2;
    mk.loads.forEach(([p, dir], i) => {
      if (i % every(mk.loads)) return;
      const [x, y] = this.particleAt(t, p);
      const dx = dir[0], dy = -dir[1];
      const len = sz * 3.5;
      const sx = x - dx * len, sy = y - dy * len;
      ctx.beginPath();
      ctx.moveTo(sx, sy);
      ctx.lineTo(x, y);
      ctx.stroke();
      const px = -dy, py = dx;
      ctx.beginPath();
      ctx.moveTo(x, y);
      ctx.lineTo(x - dx * sz + px * sz * 0.5, y - dy * sz + py * sz * 0.5);
      ctx.lineTo(x - dx * sz - px * sz * 0.5, y - dy * sz - py * sz * 0.5);
      ctx.closePath();
      ctx.fill();
    });
    // Measuring points: gauges as dashed lines with their ends marked.
    ctx.font = '12px system-ui, sans-serif';
    mk.gauges.forEach(([name, a, b]) => {
      const [ax, ay] = this.particleAt(t, a);
      const [bx, by] = this.particleAt(t, b);
      ctx.strokeStyle = '#b5e48c';
      ctx.fillStyle = '#b5e48c';
      ctx.lineWidth = 1.5;
      ctx.setLineDash([4, 3]);
      ctx.beginPath();
      ctx.moveTo(ax, ay);
      ctx.lineTo(bx, by);
      ctx.stroke();
      ctx.setLineDash([]);
      for (const [x, y] of [[ax, ay], [bx, by]]) {
        ctx.beginPath();
        ctx.arc(x, y, 3.5, 0, 2 * Math.PI);
        ctx.fill();
      }
      ctx.fillText(name, Math.max(ax, bx) + 6, (ay + by) / 2 - 6);
    });
  }

  /** Count of screen pixels near the broken-bond colour (for tests and the status line). */
  brokenPixels() {
    this.draw();
    const c = this.canvas;
    const target = COLOURS.broken.map((v) => v * 255);
    let data;
    if (this.gl) {
      const gl = this.gl;
      data = new Uint8Array(c.width * c.height * 4);
      gl.readPixels(0, 0, c.width, c.height, gl.RGBA, gl.UNSIGNED_BYTE, data);
    } else {
      data = this.ctx.getImageData(0, 0, c.width, c.height).data;
    }
    let n = 0;
    for (let i = 0; i < data.length; i += 4) {
      if (Math.abs(data[i] - target[0]) < 40 && Math.abs(data[i + 1] - target[1]) < 40 && Math.abs(data[i + 2] - target[2]) < 40) n++;
    }
    return n;
  }

  /** The canvas pixels (RGBA, device pixels, top row first) as drawn now. */
  pixels() {
    this.draw();
    const c = this.canvas;
    if (!this.gl) return this.ctx.getImageData(0, 0, c.width, c.height).data;
    const gl = this.gl, w = c.width, h = c.height;
    const up = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, up);
    // WebGL reads bottom row first.
    const out = new Uint8Array(w * h * 4);
    for (let y = 0; y < h; y++) out.set(up.subarray((h - 1 - y) * w * 4, (h - y) * w * 4), y * w * 4);
    return out;
  }

  /** The mean colour (0–255 RGB) of the drawn bonds within `r` CSS px of the model point
   *  (x_mm, y_mm), leaving out the background between them; `n` is how many pixels it averages
   *  (for tests and the console). */
  colourAround(xMm, yMm, r = 6) {
    const data = this.pixels();
    const dpr = window.devicePixelRatio || 1;
    const [sx, sy] = this.toScreen(this.transform(), xMm, yMm);
    const w = this.canvas.width, h = this.canvas.height;
    const bg = COLOURS.background.map((v) => v * 255);
    const sum = [0, 0, 0];
    let n = 0;
    for (let y = Math.round((sy - r) * dpr); y <= Math.round((sy + r) * dpr); y++) {
      for (let x = Math.round((sx - r) * dpr); x <= Math.round((sx + r) * dpr); x++) {
        if (x < 0 || y < 0 || x >= w || y >= h) continue;
        const i = 4 * (y * w + x);
        if (Math.abs(data[i] - bg[0]) + Math.abs(data[i + 1] - bg[1]) + Math.abs(data[i + 2] - bg[2]) < 30) continue;
        for (let q = 0; q < 3; q++) sum[q] += data[i + q];
        n++;
      }
    }
    return { rgb: sum.map((v) => (n ? Math.round(v / n) : 0)), n };
  }

  /** The view (bonds, markers and a legend) as one PNG data URL. */
  toPng(title) {
    this.draw();
    const c = document.createElement('canvas');
    c.width = this.canvas.width;
    c.height = this.canvas.height;
    const ctx = c.getContext('2d');
    ctx.drawImage(this.canvas, 0, 0);
    ctx.drawImage(this.overlay, 0, 0);
    const dpr = window.devicePixelRatio || 1;
    ctx.scale(dpr, dpr);
    ctx.font = '13px system-ui, sans-serif';
    ctx.fillStyle = '#e6edf3';
    ctx.fillText(title, 12, 20);
    const items = [...this.materialLegend(), ['softening', CSS_COLOURS.soft], ['broken', CSS_COLOURS.broken]];
    items.forEach(([label, col], i) => {
      ctx.fillStyle = col;
      ctx.fillRect(12 + i * 90, 30, 14, 4);
      ctx.fillStyle = '#e6edf3';
      ctx.fillText(label, 30 + i * 90, 36);
    });
    return c.toDataURL('image/png');
  }
}
