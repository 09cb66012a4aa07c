// End-to-end test of `celproxy annotate` in a real browser (Debian's chromium, via playwright-core).
// Usage: node tests/browser/annotate_e2e.mjs URL OUT_DIR
// Places a marker by clicking, goes to the next frame, copies forward, drags a marker, undoes and
// redoes it, reloads, runs the solve and screenshots the review. Prints one JSON object: the
// expected image coordinates (from the click positions and the canvas transform) and the console
// errors; exits 1 on any failure. The Python test (tests/annotate/test_annotate_browser.py) checks the file.
import { launch } from './launch.mjs';
import path from 'node:path';

const [url, outDir] = process.argv.slice(2);

const problems = [];
const browser = await launch();
const result = { expected: {}, console: problems, steps: [] };
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 860 } });
  page.on('console', (m) => { if (m.type() === 'error') problems.push(`console: ${m.text()}`); });
  page.on('pageerror', (e) => problems.push(`pageerror: ${e.message}`));
  page.on('requestfailed', (r) => problems.push(`request failed: ${r.url()} ${r.failure()?.errorText}`));

  const ready = () => page.waitForSelector('body[data-ready="1"]', { timeout: 20000 });
  const saved = () => page.waitForFunction(() => {
    const a = window.celproxyAnnotate;
    return document.getElementById('save-state').dataset.state === 'saved' && !a.queue.running && a.queue.pending.size === 0;
  }, null, { timeout: 10000 });
  // the canvas transform: client = rect + offset + image * scale
  const transform = () => page.$eval('#canvas', (c) => {
    const r = c.getBoundingClientRect();
    return { left: r.left, top: r.top, scale: Number(c.dataset.scale), ox: Number(c.dataset.ox), oy: Number(c.dataset.oy) };
  });
  const toClient = (t, [x, y]) => [Math.round(t.left + t.ox + x * t.scale), Math.round(t.top + t.oy + y * t.scale)];
  const toImage = (t, [cx, cy]) => [(cx - t.left - t.ox) / t.scale, (cy - t.top - t.oy) / t.scale];
  const point = (f, m) => page.evaluate(([f, m]) => window.celproxyAnnotate.state.doc.frames[f].points[m], [f, m]);
  const step = (s) => result.steps.push(s);

  await page.goto(url);
  await ready();
  const t = await transform();
  if (!(t.scale > 0)) throw new Error(`canvas not fitted: ${JSON.stringify(t)}`);
  result.transform = t;

  // 1. click: place the current marker (pelvis) on frame 0, away from the figure
  const current = await page.evaluate(() => window.celproxyAnnotate.state.currentMarker);
  const click = toClient(t, [100, 300]);
  if (JSON.stringify(await transform()) !== JSON.stringify(t)) throw new Error('the canvas moved');
  await page.mouse.click(...click);
  await saved();
  result.expected.placed = { frame: 0, marker: current, xy: toImage(t, click) };
  step(`placed ${current}`);

  // 2. next frame, copy the previous frame's markers forward
  await page.keyboard.press('ArrowRight');
  await page.waitForSelector('#frame-label[data-frame="1"]');
  await page.keyboard.press('c');
  await saved();
  step('copied forward');

  // 3. drag the head marker of frame 1
  const head = await point(1, 'head');
  const t2 = await transform();
  if (JSON.stringify(t2) !== JSON.stringify(t)) throw new Error(`the canvas moved: ${JSON.stringify(t2)} != ${JSON.stringify(t)}`);
  const from = toClient(t, head);
  const to = toClient(t, [300, 60]);
  await page.mouse.move(...from);
  await page.mouse.down();
  await page.mouse.move((from[0] + to[0]) / 2, (from[1] + to[1]) / 2, { steps: 4 });
  await page.mouse.move(...to, { steps: 4 });
  await page.mouse.up();
  await saved();
  result.expected.dragged = { frame: 1, marker: 'head', from: head, xy: toImage(t, to) };
  step('dragged head');

  // 4. undo brings the head back, redo moves it again
  await page.keyboard.press('Control+z');
  await saved();
  const undone = await point(1, 'head');
  if (Math.hypot(undone[0] - head[0], undone[1] - head[1]) > 1e-3) throw new Error(`undo left head at ${undone}, expected ${head}`);
  await page.keyboard.press('Control+Shift+z');
  await saved();
  step('undo/redo');

  // 5. reload: what the page shows now comes from the file
  await page.reload();
  await ready();
  result.after_reload = { placed: await point(0, current), dragged: await point(1, 'head') };
  step('reloaded');

  // 6. limb boxes: scan frame 2's image (the collision-volume step's scan) into boxes, saved
  await page.keyboard.press('ArrowRight');
  await page.keyboard.press('ArrowRight');
  await page.waitForSelector('#frame-label[data-frame="2"]');
  await page.keyboard.press('s');
  await page.waitForFunction(() => window.celproxyAnnotate.state.mode === 'boxes');
  await saved();
  result.boxes = await page.evaluate(() => window.celproxyAnnotate.state.doc.frames[2].boxes || {});
  await page.screenshot({ path: path.join(outDir, 'boxes.png') });
  await page.keyboard.press('m');
  step('scanned boxes');

  // 7. the artist's view (three.js): the prior's pose
  await page.click('#tabs button[data-tab="view"]');
  await page.waitForFunction(() => document.getElementById('view-status').textContent.length > 0);
  await page.screenshot({ path: path.join(outDir, 'view.png') });

  // 8. run the solve from the page, wait for the overlay and the glb
  await page.click('#tabs button[data-tab="review"]');
  await page.click('#solve');
  await page.waitForSelector('#solve-state[data-state="done"], #solve-state[data-state="failed"]', { timeout: 60000 });
  const solveText = await page.$eval('#solve-state', (e) => `${e.dataset.state}: ${e.textContent}`);
  if (!solveText.startsWith('done')) throw new Error(`solve: ${solveText}`);
  await page.waitForSelector('body[data-glb="1"]', { timeout: 20000 });
  result.review = await page.evaluate(() => {
    const rv = window.celproxyAnnotate.stage.review;
    return { markers: rv.markers.length, volumes: rv.volumes.length, frames: rv.frames, overlay: window.celproxyAnnotate.stage.showReview };
  });
  await page.keyboard.press('ArrowLeft');   // frame 1: the dragged head
  await page.waitForSelector('#frame-label[data-frame="1"]');
  await page.screenshot({ path: path.join(outDir, 'review.png') });
  step('solved and reviewed');
} catch (err) {
  problems.push(`failed: ${err.message}`);
} finally {
  await browser.close();
}
console.log(JSON.stringify(result));
process.exit(problems.length ? 1 : 0);
