// The frame canvas: the drawing, its markers and limb boxes, the solve overlay; click, drag, zoom.
// Image coordinates follow celproxy: pixel (row i, column j) has its centre at x = j, y = i.
import { markerColor, errorColor } from './colors.js';

const HIT_PX = 9;        // screen pixels within which a press grabs a marker or a box corner
const DOT_PX = 4.5;

export class Stage {
  constructor(canvas, state) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.state = state;
    this.images = new Map();
    this.scale = 1; this.ox = 0; this.oy = 0; this.fitted = false;
    this.drag = null;        // {kind: 'marker'|'corner', frame, name, corner, before}
    this.hover = null;
    this.review = null;      // review payload, or null
    this.showReview = false;
    new ResizeObserver(() => this.resize()).observe(canvas.parentElement);
    canvas.addEventListener('pointerdown', (e) => this.down(e));
    canvas.addEventListener('pointermove', (e) => this.move(e));
    canvas.addEventListener('pointerup', (e) => this.up(e));
    canvas.addEventListener('pointercancel', (e) => this.up(e));
    canvas.addEventListener('wheel', (e) => this.wheel(e), { passive: false });
    canvas.addEventListener('contextmenu', (e) => e.preventDefault());
  }

  image(i) {
    const src = this.state.doc.frames[i].image;
    if (!src) return null;
    if (!this.images.has(src)) {
      const img = new Image();
      const outside = (this.state.session && this.state.session.outside) || {};
      img.dataset.src = src;
      img.onload = () => { img.dataset.ready = '1'; this.draw(); };
      img.onerror = () => { img.dataset.failed = img.dataset.failed || 'the server did not send it'; this.draw(); };
      if (src in outside && outside[src]) {
        img.dataset.failed = outside[src];  // listed outside the folder, but refused: say why
      } else if (src in outside) {
        img.src = '/outside?path=' + encodeURIComponent(src);  // allow-listed at start-up
      } else {
        img.src = '/files/' + src.split('/').map(encodeURIComponent).join('/');
      }
      this.images.set(src, img);
    }
    return this.images.get(src);
  }

  preload(i) { for (const k of [i - 1, i + 1, i + 2]) if (k >= 0 && k < this.state.nFrames) this.image(k); }

  resize() {
    const r = this.canvas.parentElement.getBoundingClientRect();
    const dpr = window.devicePixelRatio || 1;
    this.cssW = r.width; this.cssH = r.height;
    this.canvas.width = Math.round(r.width * dpr);
    this.canvas.height = Math.round(r.height * dpr);
    if (!this.fitted || !this.userZoomed) this.fit();
    this.draw();
  }

  fit() {
    const [W, H] = this.state.size;
    const s = Math.min(this.cssW / W, this.cssH / H) * 0.96;
    this.scale = s;
    this.ox = (this.cssW - W * s) / 2;
    this.oy = (this.cssH - H * s) / 2;
    this.fitted = true; this.userZoomed = false;
    this.publish();
    this.draw();
  }

  // The transform, for tests and tools: client = canvas rect + offset + image * scale.
  publish() {
    Object.assign(this.canvas.dataset, { scale: String(this.scale), ox: String(this.ox), oy: String(this.oy) });
  }

  toImage(e) {
    const r = this.canvas.getBoundingClientRect();
    return [(e.clientX - r.left - this.ox) / this.scale, (e.clientY - r.top - this.oy) / this.scale];
  }
  toScreen([x, y]) { return [this.ox + x * this.scale, this.oy + y * this.scale]; }

  wheel(e) {
    e.preventDefault();
    const [x, y] = this.toImage(e);
    const k = Math.exp(-e.deltaY * 0.0015);
    this.scale *= k;
    const r = this.canvas.getBoundingClientRect();
    this.ox = e.clientX - r.left - x * this.scale;
    this.oy = e.clientY - r.top - y * this.scale;
    this.userZoomed = true;
    this.publish();
    this.draw();
  }

  // What lies under a screen point: a marker of the frame, or a corner of a box (boxes mode).
  hit(e) {
    const r = this.canvas.getBoundingClientRect();
    const sx = e.clientX - r.left, sy = e.clientY - r.top;
    let best = null, bestD = HIT_PX;
    const consider = (item, p) => {
      const [qx, qy] = this.toScreen(p);
      const d = Math.hypot(qx - sx, qy - sy);
      if (d <= bestD) { best = item; bestD = d; }
    };
    const st = this.state;
    if (st.mode === 'boxes') {
      for (const [limb, quad] of Object.entries(st.boxes())) quad.forEach((p, c) => consider({ kind: 'corner', name: limb, corner: c }, p));
      return best;
    }
    const pts = st.points();
    for (const [m, p] of Object.entries(pts)) {
      if (!p) continue;
      const [qx, qy] = this.toScreen(p);
      const d = Math.hypot(qx - sx, qy - sy) - (m === st.currentMarker ? 1 : 0); // the current marker wins ties
      if (d <= bestD) { best = { kind: 'marker', name: m }; bestD = d; }
    }
    return best;
  }

  down(e) {
    if (e.button !== 0) return;
    this.canvas.focus();
    const st = this.state;
    const at = this.toImage(e);
    const target = this.hit(e);
    const frame = st.frame;
    const before = [[frame, JSON.parse(JSON.stringify({ points: st.points(frame), boxes: st.boxes(frame) }))]];
    if (target && target.kind === 'marker') {
      st.setMarker(st.markers.indexOf(target.name));
      this.drag = { ...target, frame, before, moved: false };
    } else if (target && target.kind === 'corner') {
      st.setLimb(st.session.limbs.findIndex((l) => l.name === target.name));
      this.drag = { ...target, frame, before, moved: false };
    } else if (st.mode === 'markers') {
      st.points(frame)[st.currentMarker] = at;   // place the current marker here; keep dragging to adjust
      this.drag = { kind: 'marker', name: st.currentMarker, frame, before, moved: true, placed: true };
    } else {
      this.addBox(frame, before);
      return;
    }
    this.canvas.setPointerCapture(e.pointerId);
    this.draw();
  }

  move(e) {
    const st = this.state;
    if (!this.drag) {
      const h = this.hit(e);
      const name = h ? h.name : null;
      if (name !== this.hover) { this.hover = name; this.canvas.style.cursor = h ? 'grab' : 'crosshair'; this.draw(); }
      return;
    }
    const at = this.toImage(e);
    const d = this.drag;
    if (d.kind === 'marker') st.points(d.frame)[d.name] = at;
    else st.boxes(d.frame)[d.name][d.corner] = at;
    d.moved = true;
    this.draw();
  }

  up(e) {
    const d = this.drag;
    if (!d) return;
    this.drag = null;
    if (this.canvas.hasPointerCapture(e.pointerId)) this.canvas.releasePointerCapture(e.pointerId);
    if (!d.moved) return;
    const st = this.state;
    if (d.kind === 'marker') st.points(d.frame)[d.name] = this.toImage(e);
    else st.boxes(d.frame)[d.name][d.corner] = this.toImage(e);
    const after = [[d.frame, JSON.parse(JSON.stringify({ points: st.points(d.frame), boxes: st.boxes(d.frame) }))]];
    const norm = ([[i, f]]) => [[i, Object.keys(f.boxes || {}).length ? f : { points: f.points }]];
    st.record(d.placed ? `place ${d.name}` : `move ${d.name}`, norm(d.before), norm(after));
    if (d.placed) st.setMarker(st.nextTodo());
  }

  // Boxes mode, a press on empty canvas: a box for the selected limb around its axis (when it has none).
  addBox(frame, before) {
    const st = this.state;
    const limb = st.currentLimb;
    const pts = st.points(frame);
    const a = pts[limb.start], b = pts[limb.end];
    if (!a || !b || st.boxes(frame)[limb.name]) return;
    const dx = b[0] - a[0], dy = b[1] - a[1], len = Math.hypot(dx, dy);
    if (len < 1) return;
    const w = Math.max(3, 0.15 * len), nx = dy / len * w, ny = -dx / len * w;
    const quad = [[a[0] + nx, a[1] + ny], [b[0] + nx, b[1] + ny], [b[0] - nx, b[1] - ny], [a[0] - nx, a[1] - ny]];
    st.edit([frame], (s) => { const f = s.doc.frames[frame]; f.boxes = { ...(f.boxes || {}), [limb.name]: quad }; }, `box ${limb.name}`);
    void before;
  }

  draw() {
    const st = this.state, ctx = this.ctx;
    if (!this.cssW) return;
    const dpr = window.devicePixelRatio || 1;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, this.cssW, this.cssH);
    const [W, H] = st.size, s = this.scale;
    const img = this.image(st.frame);
    ctx.fillStyle = '#fff';
    ctx.fillRect(this.ox - 0.5 * s, this.oy - 0.5 * s, W * s, H * s);
    if (img && img.dataset.ready) {
      ctx.imageSmoothingEnabled = s < 2;
      ctx.drawImage(img, this.ox - 0.5 * s, this.oy - 0.5 * s, W * s, H * s);
    } else if (img && img.dataset.failed) {
      ctx.fillStyle = '#a00'; ctx.font = '13px sans-serif';
      ctx.fillText(`cannot show ${img.dataset.src}: ${img.dataset.failed}`, this.ox + 8, this.oy + 20);
    }
    ctx.strokeStyle = '#555'; ctx.lineWidth = 1;
    ctx.strokeRect(this.ox - 0.5 * s, this.oy - 0.5 * s, W * s, H * s);
    if (this.showReview && this.review) this.drawReview();
    this.drawBoxes();
    this.drawMarkers();
  }

  drawMarkers() {
    const st = this.state, ctx = this.ctx, pts = st.points();
    const parents = st.session.parents;
    const faint = st.mode === 'boxes' ? 0.45 : 1;
    ctx.globalAlpha = 0.7 * faint;
    ctx.lineWidth = 1.5;
    for (const [m, p] of Object.entries(pts)) {
      let q = parents[m];
      while (q && !(q in pts)) q = parents[q];
      if (!p || !q || !pts[q]) continue;
      ctx.strokeStyle = markerColor(m);
      ctx.beginPath(); ctx.moveTo(...this.toScreen(p)); ctx.lineTo(...this.toScreen(pts[q])); ctx.stroke();
    }
    ctx.globalAlpha = faint;
    for (const [m, p] of Object.entries(pts)) {
      if (!p) continue;
      const [x, y] = this.toScreen(p);
      ctx.fillStyle = markerColor(m);
      ctx.strokeStyle = '#000';
      ctx.lineWidth = 1;
      ctx.beginPath(); ctx.arc(x, y, DOT_PX, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    }
    // suggested markers, not confirmed: hollow rings, red (unsure) to green (sure)
    const sug = st.suggested();
    ctx.lineWidth = 2.5;
    for (const [m, s] of Object.entries(sug)) {
      const [x, y] = this.toScreen(s.at);
      ctx.strokeStyle = `hsl(${Math.round(120 * s.confidence)}, 85%, 42%)`;
      ctx.beginPath(); ctx.arc(x, y, DOT_PX + 1, 0, 2 * Math.PI); ctx.stroke();
    }
    const cur = st.currentMarker;
    const label = (m, p) => {
      const [x, y] = this.toScreen(p);
      ctx.font = '12px system-ui, sans-serif';
      ctx.lineWidth = 3; ctx.strokeStyle = 'rgba(0,0,0,.75)'; ctx.strokeText(m, x + 8, y - 8);
      ctx.fillStyle = '#fff'; ctx.fillText(m, x + 8, y - 8);
    };
    if (st.mode === 'markers' && !pts[cur] && sug[cur]) label(`${cur} (suggested, ${Math.round(100 * sug[cur].confidence)}% sure)`, sug[cur].at);
    if (st.mode === 'markers' && pts[cur]) {
      const [x, y] = this.toScreen(pts[cur]);
      ctx.strokeStyle = '#fff'; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.arc(x, y, DOT_PX + 4, 0, 2 * Math.PI); ctx.stroke();
      label(cur, pts[cur]);
    }
    if (this.hover && this.hover !== cur && pts[this.hover] && st.mode === 'markers') label(this.hover, pts[this.hover]);
    ctx.globalAlpha = 1;
  }

  drawBoxes() {
    const st = this.state, ctx = this.ctx;
    const boxes = st.boxes();
    const on = st.mode === 'boxes';
    for (const [limb, quad] of Object.entries(boxes)) {
      const sel = on && limb === st.currentLimb.name;
      ctx.beginPath();
      quad.forEach((p, c) => (c ? ctx.lineTo(...this.toScreen(p)) : ctx.moveTo(...this.toScreen(p))));
      ctx.closePath();
      ctx.fillStyle = sel ? 'rgba(79,163,255,.25)' : 'rgba(200,120,255,.12)';
      ctx.strokeStyle = sel ? '#4fa3ff' : 'rgba(200,120,255,.8)';
      ctx.lineWidth = sel ? 2 : 1;
      ctx.fill(); ctx.stroke();
      if (on) for (const p of quad) {
        const [x, y] = this.toScreen(p);
        ctx.fillStyle = sel ? '#fff' : '#c878ff';
        ctx.fillRect(x - 3.5, y - 3.5, 7, 7);
      }
    }
  }

  drawReview() {
    const st = this.state, ctx = this.ctx, rv = this.review, f = st.frame;
    if (f >= rv.frames) return;
    ctx.save();
    ctx.setLineDash([5, 4]);
    ctx.lineWidth = 1.3;
    ctx.strokeStyle = 'rgba(0,190,220,.9)';
    for (const v of rv.volumes) {
      const q = v.outline[f];
      if (!q || q.some((p) => !p || p[0] === null)) continue;
      ctx.beginPath();
      q.forEach((p, c) => (c ? ctx.lineTo(...this.toScreen(p)) : ctx.moveTo(...this.toScreen(p))));
      ctx.closePath(); ctx.stroke();
    }
    ctx.setLineDash([]);
    rv.markers.forEach((m, k) => {
      const p = rv.points[f][k];
      if (!p || p[0] === null) return;
      const [x, y] = this.toScreen(p);
      const err = rv.error_px[f][k];
      ctx.strokeStyle = errorColor(err);
      ctx.lineWidth = 2;
      if (rv.filled[f][k]) {  // not drawn: the point comes from the prior; a hollow diamond
        ctx.beginPath(); ctx.moveTo(x, y - 7); ctx.lineTo(x + 7, y); ctx.lineTo(x, y + 7); ctx.lineTo(x - 7, y); ctx.closePath(); ctx.stroke();
      } else {
        ctx.beginPath(); ctx.arc(x, y, 8, 0, 2 * Math.PI); ctx.stroke();
      }
    });
    ctx.restore();
  }
}
