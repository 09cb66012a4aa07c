// The artist's view (paper §3.1.3): the motion prior's pose under an orthographic camera at
// (azimuth, elevation) relative to the character, with the drawn frame's markers laid over it
// (centred and scaled to the same height) so the view can be turned until the two match.
// Relative → the prior's world: world azimuth = relative + facing yaw + 180 (celproxy.commands.align.run_align, celproxy.core.view.world_azimuth).
import * as THREE from 'three';
import { request } from './api.js';
import { Viewer, note } from './viewer3d.js';
import { markerColor } from './colors.js';

const $ = (id) => document.getElementById(id);
const wrap = (a) => ((a + 180) % 360 + 360) % 360 - 180;

export async function setup({ state, say }) {
  const box = $('prior-view');
  const prior = await request('GET', '/api/prior');
  if (!prior.available) {
    note(box, prior.message);
    for (const id of ['view-auto', 'view-save', 'view-az', 'view-el', 'prior-frame']) $(id).disabled = true;
    return;
  }
  const cam = new THREE.OrthographicCamera(-1, 1, 1.1, -1.1, 0.01, 100);
  const viewer = new Viewer(box, cam);
  viewer.controls.enablePan = false;
  const overlay = box.querySelector('canvas.overlay');
  const M = prior.markers.length;
  const geo = new THREE.SphereGeometry(0.035, 12, 8);
  const dots = prior.markers.map((m) => {
    const s = new THREE.Mesh(geo, new THREE.MeshStandardMaterial({ color: markerColor(m) }));
    viewer.scene.add(s);
    return s;
  });
  const bonePos = new Float32Array(M * 6);
  const bones = new THREE.LineSegments(new THREE.BufferGeometry(), new THREE.LineBasicMaterial({ color: 0xdddddd }));
  bones.geometry.setAttribute('position', new THREE.BufferAttribute(bonePos, 3));
  viewer.scene.add(bones);
  const target = new THREE.Vector3();
  let priorFrame = 0, mapping = null;   // mapping: per drawn frame, the prior file frame (after an automatic view)

  $('prior-frame').max = String(prior.points.length - 1);
  $('prior-note').textContent = `${prior.name}: ${prior.points.length} poses. Drag to turn the view, or use the sliders, until the prior (3D) matches the drawn markers (outlined). Left markers blue, right orange.`;

  function pose(k) {
    const P = prior.points[k];
    P.forEach((p, j) => { if (p) dots[j].position.set(...p); dots[j].visible = !!p; });
    prior.parents.forEach((q, j) => {
      const a = P[j], b = q >= 0 ? P[q] : null;
      bonePos.set(a && b ? [...a, ...b] : [0, 0, 0, 0, 0, 0], j * 6);
    });
    bones.geometry.attributes.position.needsUpdate = true;
    const c = P[prior.markers.indexOf('pelvis')] || P.find((p) => p);
    target.set(c[0], c[1], c[2]);
  }

  function setView(az, el) {  // relative degrees
    const waz = THREE.MathUtils.degToRad(wrap(az + prior.facing_yaw + 180)), wel = THREE.MathUtils.degToRad(el);
    const back = new THREE.Vector3(Math.sin(waz) * Math.cos(wel), Math.sin(wel), Math.cos(waz) * Math.cos(wel));
    cam.position.copy(target).addScaledVector(back, 10);
    cam.up.set(0, 1, 0);
    viewer.controls.target.copy(target);
    cam.lookAt(target);
    viewer.controls.update();
    showSliders(az, el);
    viewer.render();
  }

  function currentView() {
    const back = cam.position.clone().sub(viewer.controls.target).normalize();
    const el = THREE.MathUtils.radToDeg(Math.asin(THREE.MathUtils.clamp(back.y, -1, 1)));
    const waz = THREE.MathUtils.radToDeg(Math.atan2(back.x, back.z));
    return [wrap(waz - prior.facing_yaw - 180), el];
  }

  function showSliders(az, el) {
    $('view-az').value = String(Math.round(az)); $('view-az-out').textContent = `${az.toFixed(1)}°`;
    $('view-el').value = String(Math.round(el)); $('view-el-out').textContent = `${el.toFixed(1)}°`;
  }

  // the drawn frame's markers over the prior's projection, matched by centroid and height
  function drawOverlay() {
    const ctx = overlay.getContext('2d');
    const w = viewer.width, h = viewer.height, dpr = window.devicePixelRatio || 1;
    overlay.width = Math.round(w * dpr); overlay.height = Math.round(h * dpr);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    const drawn = state.points();
    const common = prior.markers.filter((m, j) => drawn[m] && prior.points[priorFrame][j]);
    if (common.length < 3) return;
    const v = new THREE.Vector3();
    const scr = common.map((m) => {
      v.set(...prior.points[priorFrame][prior.markers.indexOf(m)]).project(cam);
      return [(v.x + 1) / 2 * w, (1 - v.y) / 2 * h];
    });
    const d2 = common.map((m) => drawn[m]);
    const stats = (pts) => {
      const c = [0, 1].map((a) => pts.reduce((s, p) => s + p[a], 0) / pts.length);
      const ys = pts.map((p) => p[1]);
      return [c, Math.max(...ys) - Math.min(...ys) || 1];
    };
    const [cp, hp] = stats(scr), [cd, hd] = stats(d2);
    const k = hp / hd;
    const map = (p) => [cp[0] + (p[0] - cd[0]) * k, cp[1] + (p[1] - cd[1]) * k];
    ctx.lineWidth = 2;
    for (const m of common) {
      let q = state.session.parents[m];
      while (q && !drawn[q]) q = state.session.parents[q];
      if (!q) continue;
      ctx.strokeStyle = markerColor(m); ctx.globalAlpha = 0.55;
      ctx.beginPath(); ctx.moveTo(...map(drawn[m])); ctx.lineTo(...map(drawn[q])); ctx.stroke();
    }
    ctx.globalAlpha = 1;
    let err = 0;
    common.forEach((m, j) => {
      const p = map(drawn[m]);
      err += (p[0] - scr[j][0]) ** 2 + (p[1] - scr[j][1]) ** 2;
      ctx.strokeStyle = markerColor(m);
      ctx.beginPath(); ctx.arc(p[0], p[1], 5, 0, 2 * Math.PI); ctx.stroke();
    });
    const rms = Math.sqrt(err / common.length) / hp;
    ctx.fillStyle = '#e6e6e6'; ctx.font = '12px system-ui, sans-serif';
    ctx.fillText(`mismatch ${(100 * rms).toFixed(1)} % of the height`, 8, h - 10);
  }
  viewer.afterRender = [drawOverlay];

  function setPriorFrame(k) {
    priorFrame = Math.max(0, Math.min(prior.points.length - 1, k));
    $('prior-frame').value = String(priorFrame);
    $('prior-frame-out').textContent = String(prior.file_frames[priorFrame]);
    const [az, el] = currentView();
    pose(priorFrame);
    setView(az, el);
  }
  function followDrawing() {
    if (!mapping) return viewer.render();
    const f = mapping[state.frame];
    let best = 0;
    prior.file_frames.forEach((ff, k) => { if (Math.abs(ff - f) < Math.abs(prior.file_frames[best] - f)) best = k; });
    setPriorFrame(best);
  }

  viewer.controls.addEventListener('change', () => showSliders(...currentView()));
  const fromSliders = () => setView(Number($('view-az').value), Number($('view-el').value));
  $('view-az').addEventListener('input', fromSliders);
  $('view-el').addEventListener('input', fromSliders);
  $('prior-frame').addEventListener('input', () => setPriorFrame(Number($('prior-frame').value)));
  state.addEventListener('change', (e) => { if (e.detail === 'frame' || e.detail === 'points') followDrawing(); });
  window.addEventListener('celproxy-tab', (e) => { if (e.detail === 'view') viewer.resize(); });

  const status = (t) => { $('view-status').textContent = t; };
  const describe = (v) => v ? `Stored view: azimuth ${v.azimuth.toFixed(1)}°, elevation ${v.elevation.toFixed(1)}° (${v.source === 'manual' ? 'set here; the solve uses it' : 'searched; the solve searches it again (and the mirroring)'}).` : 'No view stored: the solve searches it.';
  $('view-save').addEventListener('click', async () => {
    const [azimuth, elevation] = currentView();
    try { status(describe((await request('PUT', '/api/view', { azimuth, elevation, source: 'manual' })).view)); }
    catch (err) { say(err.message, true); }
  });
  $('view-clear').addEventListener('click', async () => { await request('DELETE', '/api/view'); status(describe(null)); });
  $('view-auto').addEventListener('click', async () => {
    status('Searching the view…');
    $('view-auto').disabled = true;
    try {
      const v = await request('POST', '/api/view/auto');
      mapping = v.prior_frames;
      followDrawing();
      setView(v.azimuth, v.elevation);
      await request('PUT', '/api/view', { azimuth: v.azimuth, elevation: v.elevation, source: 'searched' });
      status(`Automatic view: azimuth ${v.azimuth.toFixed(1)}°, elevation ${v.elevation.toFixed(1)}°${v.mirrored ? ', mirrored labels' : ''} (cost ${v.cost.toFixed(3)})` +
        (v.runner_up ? `; a close runner-up at azimuth ${v.runner_up.azimuth.toFixed(0)}° (world)` : '') + '. The prior now follows the timeline.');
    } catch (err) { status(''); say(err.message, true); }
    finally { $('view-auto').disabled = false; }
  });

  const stored = (await request('GET', '/api/view')).view;
  status(describe(stored));
  pose(0);
  setView(stored ? stored.azimuth : 90, stored ? stored.elevation : 0);
  viewer.resize();
}
