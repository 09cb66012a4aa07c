// The side panel's marker and limb lists, and the timeline (frame label and strip).
import { markerColor } from './colors.js';

export class MarkerList {
  constructor(list, limbList, summary, state) {
    this.list = list; this.limbList = limbList; this.summary = summary; this.state = state;
    list.addEventListener('click', (e) => {
      const li = e.target.closest('li');
      if (li) state.setMarker(Number(li.dataset.index));
    });
    limbList.addEventListener('click', (e) => {
      const li = e.target.closest('li');
      if (li) state.setLimb(Number(li.dataset.index));
    });
  }

  render() {
    const st = this.state, f = st.frame;
    const boxes = st.mode === 'boxes';
    this.list.hidden = boxes; this.limbList.hidden = !boxes;
    const done = st.decided(f), M = st.markers.length;
    const nBoxes = Object.keys(st.boxes()).length;
    this.summary.textContent = boxes
      ? `Frame ${f}: ${nBoxes} of ${st.session.limbs.length} limb boxes. Click on the frame to add the selected limb's box, drag corners.`
      : `Frame ${f}: ${done} of ${M} markers done (set or marked not visible).`;
    this.list.replaceChildren(...st.markers.map((m, k) => {
      const li = document.createElement('li');
      li.dataset.index = k; li.dataset.marker = m; li.dataset.status = st.status(f, m);
      li.style.setProperty('--c', markerColor(m));
      if (k === st.marker) li.className = 'current';
      const tip = { set: 'set', hidden: 'not visible', todo: 'not annotated yet', suggested: 'suggested, not confirmed (Enter accepts the frame)' }[li.dataset.status];
      li.title = `${m}: ${tip}`;
      li.innerHTML = '<span class="dot"></span><span></span>';
      li.lastChild.textContent = m;
      return li;
    }));
    const b = st.boxes();
    this.limbList.replaceChildren(...st.session.limbs.map((l, k) => {
      const li = document.createElement('li');
      li.dataset.index = k; li.dataset.limb = l.name; li.dataset.status = b[l.name] ? 'set' : 'todo';
      li.style.setProperty('--c', '#c878ff');
      if (k === st.limb) li.className = 'current';
      li.title = `${l.name}: ${l.start} → ${l.end}`;
      li.innerHTML = '<span class="dot"></span><span></span>';
      li.lastChild.textContent = l.name;
      return li;
    }));
  }
}

// The frame strip: one cell per frame, green when every marker is decided, amber when some are.
export class Timeline {
  constructor(strip, label, state) {
    this.strip = strip; this.label = label; this.state = state;
    this.ctx = strip.getContext('2d');
    new ResizeObserver(() => this.render()).observe(strip);
    const go = (e) => {
      const r = strip.getBoundingClientRect();
      state.setFrame(Math.floor((e.clientX - r.left) / r.width * state.nFrames));
    };
    strip.addEventListener('pointerdown', (e) => { strip.setPointerCapture(e.pointerId); go(e); });
    strip.addEventListener('pointermove', (e) => { if (e.buttons & 1) go(e); });
  }

  render() {
    const st = this.state, F = st.nFrames, M = st.markers.length;
    this.label.textContent = `frame ${st.frame} / ${F - 1}`;
    this.label.dataset.frame = st.frame;
    const r = this.strip.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
    if (!r.width) return;
    this.strip.width = Math.round(r.width * dpr); this.strip.height = Math.round(r.height * dpr);
    const ctx = this.ctx;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, r.width, r.height);
    const w = r.width / F;
    for (let i = 0; i < F; i++) {
      const d = st.decided(i);
      ctx.fillStyle = d === M ? '#3ccf72' : d > 0 ? '#f0b429' : '#4a4f57';
      ctx.fillRect(i * w + (w > 4 ? 0.5 : 0), 4, Math.max(1, w - (w > 4 ? 1 : 0)), r.height - 8);
    }
    ctx.strokeStyle = '#fff'; ctx.lineWidth = 2;
    ctx.strokeRect(st.frame * w + 1, 1, Math.max(2, w - 2), r.height - 2);
  }
}
