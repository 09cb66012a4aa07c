// Review: run the solve, lay its reprojected proxies over the frames, and show proxy.glb in 3D,
// scrubbed with the timeline (glTF keyframe i is drawn frame i, at i / fps seconds).
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { request } from './api.js';
import { Viewer, note } from './viewer3d.js';
import { errorColor, ERROR_STEPS, markerColor } from './colors.js';

const $ = (id) => document.getElementById(id);
const POLL_MS = 400;

export async function setup({ state, stage, session, say, queue }) {
  const box = $('glb-view');
  const cam = new THREE.PerspectiveCamera(35, 1, 0.05, 200);
  const viewer = new Viewer(box, cam);
  let model = null, mixer = null, fps = 24;
  note(box, 'Run the solve to see the proxies in 3D.');

  const solveState = (s, text) => { const el = $('solve-state'); el.dataset.state = s; el.textContent = text; };
  if (!session.prior) {
    $('solve').disabled = true;
    solveState('idle', 'The solve needs a motion prior: start with --prior CLIP.bvh.');
  }

  function scrub() {
    if (!mixer) return;
    mixer.setTime(state.frame / fps);
    viewer.render();
  }
  state.addEventListener('change', (e) => { if (e.detail === 'frame') scrub(); });
  window.addEventListener('celproxy-tab', (e) => { if (e.detail === 'review') viewer.resize(); });

  function legend(rv) {
    const rows = rv.markers.map((m) => {
      const e = rv.per_marker[m] || {};
      return `<span><span class="sw" style="background:${errorColor(e.rms_px)}"></span>${m}</span>` +
        `<span>${e.rms_px === undefined || e.rms_px === null ? '–' : e.rms_px.toFixed(2)} px</span><span class="muted">${e.filled_frames ? e.filled_frames + ' filled' : ''}</span>`;
    });
    const steps = ERROR_STEPS.map(([l, c], k) => `<span class="sw" style="background:${c}"></span>${k ? '≥ ' + ERROR_STEPS[k - 1][0] : ''}${l < Infinity ? ' < ' + l : ''} px`).join(' &nbsp; ');
    $('legend').innerHTML = `<span class="muted">marker</span><span class="muted">RMS</span><span></span>${rows.join('')}<span class="muted" style="grid-column: 1 / -1">${steps}; ◇ filled from the prior</span>`;
    $('report-lines').textContent = rv.lines.join('\n');
  }

  async function loadGlb(run) {
    const gltf = await new GLTFLoader().loadAsync(`/files/${session.output}/proxy.glb?run=${run}`);
    if (model) viewer.scene.remove(model);
    model = gltf.scene;
    fps = (gltf.asset.extras && gltf.asset.extras.fps) || fps;
    const mat = new THREE.MeshStandardMaterial({ color: 0x8fb8de, transparent: true, opacity: 0.55, roughness: 0.6 });
    const dot = new THREE.SphereGeometry(0.02, 10, 6);
    model.traverse((o) => {
      if (o.isMesh) o.material = mat;
      if (o.name.startsWith('marker_')) o.add(new THREE.Mesh(dot, new THREE.MeshBasicMaterial({ color: markerColor(o.name.slice(7)) })));
    });
    viewer.scene.add(model);
    mixer = new THREE.AnimationMixer(model);
    for (const clip of gltf.animations) mixer.clipAction(clip).play();
    mixer.setTime(0);
    // frame the character (the nodes' positions at frame 0)
    const b = new THREE.Box3();
    model.traverse((o) => { if (o.name.startsWith('marker_')) b.expandByPoint(o.getWorldPosition(new THREE.Vector3())); });
    const c = b.getCenter(new THREE.Vector3()), size = Math.max(b.getSize(new THREE.Vector3()).length(), 1);
    const camNode = model.getObjectByName('camera');
    const dir = camNode ? camNode.getWorldPosition(new THREE.Vector3()).sub(c).setY(0).normalize() : new THREE.Vector3(0, 0, 1);
    cam.position.copy(c).addScaledVector(dir, size * 2.2).add(new THREE.Vector3(0, size * 0.4, 0));
    viewer.controls.target.copy(c);
    viewer.controls.update();
    note(box, '');
    scrub();
    document.body.dataset.glb = '1';
  }

  async function showReview(run) {
    const rv = await request('GET', '/api/review');
    if (!rv.solved) return false;
    stage.review = rv;
    stage.showReview = $('overlay-toggle').checked = true;
    stage.draw();
    legend(rv);
    try { await loadGlb(run); } catch (err) { note(box, `Could not load proxy.glb: ${err.message}`); }
    return true;
  }

  async function poll() {
    for (;;) {
      const s = await request('GET', '/api/solve');
      if (s.state === 'running') {
        if (s.step) solveState('running', `solving: ${s.step} (${Math.round(s.elapsed || 0)} s)`);
        await new Promise((r) => setTimeout(r, POLL_MS));
        continue;
      }
      return s;
    }
  }

  $('solve').addEventListener('click', async () => {
    $('solve').disabled = true;
    solveState('running', 'solving…');
    try {
      await queue.running;   // solve what is saved
      await request('POST', '/api/solve');
      const s = await poll();
      if (s.state === 'failed') { solveState('failed', s.error); say(`Solve failed: ${s.error}`, true); return; }
      await showReview(s.run);
      solveState('done', `done in ${s.seconds.toFixed(1)} s: ${s.lines[0] || ''}`);
    } catch (err) {
      solveState('failed', err.message);
    } finally {
      $('solve').disabled = false;
    }
  });

  // a solve from an earlier session: show it
  if (await showReview(0)) solveState('done', `showing the last solve in ${session.output}/`);
  viewer.resize();
}
