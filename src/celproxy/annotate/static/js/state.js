// The document being edited, the current frame / marker / limb, and undo/redo.
// A frame's editable part is {points: {marker: [x, y] | null}, boxes: {limb: [[x, y] x 4]}};
// a marker absent from points is "not annotated yet", null is "not visible".

const clone = (v) => JSON.parse(JSON.stringify(v));

export function editable(frame) {
  const out = { points: clone(frame.points || {}) };
  if (frame.boxes && Object.keys(frame.boxes).length) out.boxes = clone(frame.boxes);
  return out;
}

export class State extends EventTarget {
  constructor(session, doc) {
    super();
    this.session = session;
    this.doc = doc;
    this.frame = 0;
    this.marker = 0;
    this.limb = 0;
    this.mode = 'markers';
    this.undoStack = [];
    this.redoStack = [];
    this.saver = null; // set by main: (indices) => Promise
  }

  get markers() { return this.doc.markers; }
  get nFrames() { return this.doc.frames.length; }
  get size() { return this.doc.image_size; }
  get currentMarker() { return this.markers[this.marker]; }
  get currentLimb() { return this.session.limbs[this.limb]; }
  points(i = this.frame) { return this.doc.frames[i].points || (this.doc.frames[i].points = {}); }
  boxes(i = this.frame) { return this.doc.frames[i].boxes || {}; }
  // markers suggested (celproxy propagate) and not confirmed: {marker: {at, source, confidence}}
  suggested(i = this.frame) {
    const s = this.doc.frames[i].suggested || {}, p = this.points(i);
    return Object.fromEntries(Object.entries(s).filter(([m, v]) => v && !(m in p)));
  }

  // Take the server's frames (after propagate / accept), suggestions included.
  takeFrames(frames) {
    for (const [i, fr] of Object.entries(frames)) {
      const f = this.doc.frames[Number(i)];
      f.points = clone(fr.points || {});
      if (fr.suggested) f.suggested = clone(fr.suggested); else delete f.suggested;
    }
    this.emit('points');
  }

  // The suggestion the propagation is least sure of: [frame, marker index] or null.
  leastSure() {
    let best = null;
    for (let i = 0; i < this.nFrames; i++) {
      for (const [m, s] of Object.entries(this.suggested(i))) {
        if (!best || s.confidence < best[2]) best = [i, this.markers.indexOf(m), s.confidence];
      }
    }
    return best && [best[0], best[1]];
  }

  emit(what) { this.dispatchEvent(new CustomEvent('change', { detail: what })); }

  setFrame(i) {
    const f = Math.max(0, Math.min(this.nFrames - 1, i));
    if (f !== this.frame) { this.frame = f; this.emit('frame'); }
  }
  setMarker(k) { this.marker = (k + this.markers.length) % this.markers.length; this.emit('marker'); }
  setLimb(k) { this.limb = (k + this.session.limbs.length) % this.session.limbs.length; this.emit('marker'); }
  setMode(mode) { this.mode = mode; this.emit('mode'); }

  status(i, m) {
    const p = this.points(i);
    if (!(m in p)) return m in this.suggested(i) ? 'suggested' : 'todo';
    return p[m] === null ? 'hidden' : 'set';
  }

  decided(i) { return this.markers.filter((m) => ['set', 'hidden'].includes(this.status(i, m))).length; }

  // Change frames `indices` with `mutate(state)`; recorded for undo, saved at once.
  edit(indices, mutate, label = 'edit') {
    const before = indices.map((i) => [i, editable(this.doc.frames[i])]);
    mutate(this);
    const after = indices.map((i) => [i, editable(this.doc.frames[i])]);
    this.record(label, before, after);
  }

  // Record frames the server changed (interpolation): `before` taken by the caller.
  record(label, before, after) {
    if (JSON.stringify(before) === JSON.stringify(after)) return;
    this.undoStack.push({ label, before, after });
    this.redoStack.length = 0;
    this.apply(after);
  }

  apply(entries) {
    for (const [i, fr] of entries) {
      const f = this.doc.frames[i];
      f.points = clone(fr.points);
      if (fr.boxes) f.boxes = clone(fr.boxes); else delete f.boxes;
    }
    this.emit('points');
    return this.saver ? this.saver(entries.map(([i]) => i)) : Promise.resolve();
  }

  undo() {
    const e = this.undoStack.pop();
    if (!e) return null;
    this.redoStack.push(e);
    this.apply(e.before);
    return e.label;
  }

  redo() {
    const e = this.redoStack.pop();
    if (!e) return null;
    this.undoStack.push(e);
    this.apply(e.after);
    return e.label;
  }

  // The next marker (after the current one) not annotated yet in this frame; else simply the next.
  nextTodo() {
    const M = this.markers.length;
    for (let s = 1; s <= M; s++) {
      const k = (this.marker + s) % M;
      if (!['set', 'hidden'].includes(this.status(this.frame, this.markers[k]))) return k;
    }
    return (this.marker + 1) % M;
  }
}
