// celproxy annotate: wires the document, the frame canvas, the lists, the keys and the 3D panels.
import { request, SaveQueue } from './api.js';
import { State, editable } from './state.js';
import { Stage } from './stage.js';
import { MarkerList, Timeline } from './panels.js';
import { actionFor, renderKeys } from './keys.js';

const $ = (id) => document.getElementById(id);

function say(text, isError = false) {
  const m = $('message');
  m.textContent = text || '';
  m.classList.toggle('error', !!isError);
}

function setSaveState(state, err) {
  const el = $('save-state');
  el.dataset.state = state;
  el.textContent = { saving: 'saving…', saved: 'saved', error: 'not saved' }[state] || state;
  if (state === 'error') {
    say(`Not saved: ${err.message}`, true);
    if (err.status === 409 && err.body && err.body.conflict) {
      $('conflict-text').textContent = err.message;
      $('conflict').hidden = false;
    }
  }
}

// The file changed on disk (another program wrote, corrupted or deleted it): reload it, or overwrite it
// with every frame of this page's drawing.
function setupConflict(state, queue) {
  $('conflict-reload').addEventListener('click', async () => {
    try {
      await request('POST', '/api/drawing/reload');
      window.location.reload();
    } catch (err) { say(`Could not reload: ${err.message}`, true); }
  });
  $('conflict-overwrite').addEventListener('click', async () => {
    const frames = {};
    for (let i = 0; i < state.nFrames; i++) frames[i] = editable(state.doc.frames[i]);
    try {
      setSaveState('saving');
      await request('PUT', '/api/frames', { frames, overwrite: true });
      $('conflict').hidden = true;
      setSaveState('saved');
      say('Overwrote the file with this page\'s drawing.');
    } catch (err) { setSaveState('error', err); }
  });
}

async function main() {
  const [session, doc] = await Promise.all([request('GET', '/api/session'), request('GET', '/api/drawing')]);
  $('file-name').textContent = `${session.folder}/${session.drawing}${session.drawing_exists ? '' : ' (created on the first save)'}`;
  const state = new State(session, doc);
  const stage = new Stage($('canvas'), state);
  const list = new MarkerList($('marker-list'), $('limb-list'), $('frame-summary'), state);
  const timeline = new Timeline($('strip'), $('frame-label'), state);
  const queue = new SaveQueue((i) => editable(state.doc.frames[i]), setSaveState, () => {});
  state.saver = (indices) => queue.push(indices);
  setupConflict(state, queue);
  window.celproxyAnnotate = { state, stage, queue };  // for the browser test and the console
  $('interp-end').value = String(state.nFrames - 1);
  for (const id of ['interp-start', 'interp-end']) $(id).max = String(state.nFrames - 1);

  const render = () => { stage.draw(); list.render(); timeline.render(); $('delete-box').hidden = state.mode !== 'boxes'; };
  state.addEventListener('change', (e) => {
    if (e.detail === 'frame') { stage.preload(state.frame); say(''); }
    render();
  });

  const act = {
    nextFrame: () => state.setFrame(state.frame + 1),
    prevFrame: () => state.setFrame(state.frame - 1),
    nextMarker: () => (state.mode === 'boxes' ? state.setLimb(state.limb + 1) : state.setMarker(state.marker + 1)),
    prevMarker: () => (state.mode === 'boxes' ? state.setLimb(state.limb - 1) : state.setMarker(state.marker - 1)),
    hide: () => {
      const m = state.currentMarker;
      state.edit([state.frame], (s) => { s.points()[m] = null; }, `hide ${m}`);
      state.setMarker(state.nextTodo());
    },
    clear: () => {
      if (state.mode === 'boxes') {
        const limb = state.currentLimb.name;
        state.edit([state.frame], (s) => { const f = s.doc.frames[s.frame]; if (f.boxes) delete f.boxes[limb]; }, `delete box ${limb}`);
      } else {
        const m = state.currentMarker;
        state.edit([state.frame], (s) => { delete s.points()[m]; }, `clear ${m}`);
      }
    },
    copyPrev: () => {
      if (state.frame === 0) return say('Frame 0 has no previous frame.');
      const src = state.points(state.frame - 1);
      state.edit([state.frame], (s) => { s.doc.frames[s.frame].points = JSON.parse(JSON.stringify(src)); }, 'copy previous');
      say(`Copied ${Object.keys(src).length} markers from frame ${state.frame - 1}.`);
    },
    interpolate: async () => {
      const start = Number($('interp-start').value), end = Number($('interp-end').value);
      await queue.running;  // the server interpolates what is saved
      const before = [];
      for (let i = start; i <= end && i < state.nFrames; i++) before.push([i, editable(state.doc.frames[i])]);
      try {
        const res = await request('POST', '/api/interpolate', { start, end });
        const changed = Object.keys(res.frames).map(Number);
        state.record('interpolate', before.filter(([i]) => changed.includes(i)),
          changed.map((i) => [i, editable(res.frames[i])]));
        say(changed.length ? `Interpolated ${changed.length} frames between ${start} and ${end}.` : 'Nothing to interpolate: no marker is missing between two frames where it is set.');
      } catch (err) { say(err.message, true); }
    },
    suggest: async () => {
      await queue.running;  // the server suggests from what is saved
      say('Suggesting markers from the keyframes…');
      try {
        const doc = await request('POST', '/api/propagate', { keyframes: null });
        state.doc.version = doc.version;
        state.takeFrames(Object.fromEntries(doc.frames.map((f, i) => [i, f])));
        const n = doc.frames.reduce((a, f) => a + Object.keys(f.suggested || {}).length, 0);
        say(`Suggested ${n} markers; accept a frame with Enter, or the sure ones with "Accept ≥".`);
      } catch (err) { say(err.message, true); }
    },
    acceptFrame: () => accept({ frames: [state.frame] }, `frame ${state.frame}`),
    acceptSure: () => accept({ min_confidence: Number($('accept-min').value) }, `suggestions ≥ ${$('accept-min').value}`),
    leastSure: () => {
      const at = state.leastSure();
      if (!at) return say('No suggested marker left.');
      state.setFrame(at[0]); state.setMarker(at[1]);
    },
    undo: () => { const l = state.undo(); say(l ? `Undone: ${l}` : 'Nothing to undo.'); },
    redo: () => { const l = state.redo(); say(l ? `Redone: ${l}` : 'Nothing to redo.'); },
    markersMode: () => setMode('markers'),
    boxesMode: () => setMode('boxes'),
    toggleMode: () => setMode(state.mode === 'markers' ? 'boxes' : 'markers'),
    scan: async () => {
      await queue.running;
      try {
        const res = await request('POST', `/api/scan/${state.frame}`);
        const f = state.frame;
        const have = state.boxes(f);
        const fresh = Object.entries(res.boxes).filter(([limb]) => !have[limb]);
        state.edit([f], (s) => { const fr = s.doc.frames[f]; fr.boxes = { ...(fr.boxes || {}), ...Object.fromEntries(fresh) }; }, 'scan boxes');
        say(`Scan: ${fresh.length} new boxes` + (res.warnings.length ? `; ${res.warnings.length} limbs not found (${res.warnings[0]}${res.warnings.length > 1 ? ', …' : ''})` : '.'));
        setMode('boxes');
      } catch (err) { say(err.message, true); }
    },
    overlay: () => { $('overlay-toggle').checked = !$('overlay-toggle').checked; stage.showReview = $('overlay-toggle').checked; stage.draw(); },
    fit: () => stage.fit(),
    help: () => $('help').showModal(),
  };
  async function accept(body, what) {
    await queue.running;
    try {
      const res = await request('POST', '/api/accept', body);
      const changed = Object.keys(res.frames).map(Number);
      const before = changed.map((i) => [i, editable(state.doc.frames[i])]);
      state.takeFrames(res.frames);
      state.record(`accept ${what}`, before, changed.map((i) => [i, editable(res.frames[i])]));
      say(changed.length ? `Accepted the suggestions of ${changed.length} frame(s).` : 'Nothing to accept.');
      document.body.dataset.accepted = String(Number(document.body.dataset.accepted || 0) + 1);
    } catch (err) { say(err.message, true); }
  }
  function setMode(mode) {
    document.querySelector(`input[name=mode][value=${mode}]`).checked = true;
    state.setMode(mode);
  }

  document.addEventListener('keydown', (e) => {
    if (e.target.closest('input, textarea, select, dialog') && e.key !== 'Escape') return;
    const a = actionFor(e);
    if (!a || !act[a]) return;
    e.preventDefault();
    act[a]();
  });
  const click = (id, a) => $(id).addEventListener('click', () => act[a]());
  click('suggest', 'suggest'); click('accept-frame', 'acceptFrame'); click('accept-sure', 'acceptSure'); click('least-sure', 'leastSure');
  click('copy-prev', 'copyPrev'); click('hide-marker', 'hide'); click('interpolate', 'interpolate');
  click('scan-boxes', 'scan'); click('fit', 'fit'); click('help-button', 'help'); click('delete-box', 'clear');
  click('prev-frame', 'prevFrame'); click('next-frame', 'nextFrame');
  $('overlay-toggle').addEventListener('change', () => { stage.showReview = $('overlay-toggle').checked; stage.draw(); });
  for (const r of document.querySelectorAll('input[name=mode]')) r.addEventListener('change', () => state.setMode(r.value));
  renderKeys($('keys-table'));

  // tabs
  const tabs = document.querySelectorAll('#tabs button');
  for (const t of tabs) t.addEventListener('click', () => {
    for (const u of tabs) { u.setAttribute('aria-selected', String(u === t)); $(`tab-${u.dataset.tab}`).hidden = u !== t; }
    window.dispatchEvent(new CustomEvent('celproxy-tab', { detail: t.dataset.tab }));
  });

  window.addEventListener('beforeunload', (e) => { if (queue.pending.size || queue.running) e.preventDefault(); });
  setSaveState('saved');
  render();
  stage.preload(0);

  // the 3D panels: loaded apart, so that a missing WebGL never stops the annotating
  const ctx = { state, stage, session, say, queue };
  const panels = await Promise.allSettled([
    import('./priorview.js').then((m) => m.setup(ctx)),
    import('./review.js').then((m) => m.setup(ctx)),
  ]);
  for (const p of panels) if (p.status === 'rejected') say(`3D view unavailable: ${p.reason.message}`, true);
  document.body.dataset.ready = '1';
}

main().catch((err) => { say(`Could not start: ${err.message}`, true); throw err; });
