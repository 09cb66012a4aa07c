// Suggestions in the page (issue 17): place one keyframe's markers by clicking, press G (suggest), go to
// a frame between keyframes and press Enter (accept). Usage: node tests/browser/suggest_e2e.mjs URL POINTS_JSON [SHOT.png]
// POINTS_JSON: {"frame": f, "accept": a, "points": {marker: [x, y]}} — where to click; SHOT (optional):
// a screenshot of frame a + 1 after the suggestions. Prints one JSON object (where
// each marker was clicked, the page's messages, console problems); exits 1 on any failure.
import { runPage } from './launch.mjs';

const [url, pointsJson, shot] = process.argv.slice(2);
const { frame, accept, points } = JSON.parse(pointsJson);
const idle = () => window.celproxyAnnotate.queue.pending.size === 0 && !window.celproxyAnnotate.queue.running;
await runPage(url, async (page, result) => {
  result.clicked = {};
  await page.evaluate((f) => window.celproxyAnnotate.state.setFrame(f), frame);
  const box = await page.locator('#canvas').boundingBox();
  const placed = [];
  for (const [m, p] of Object.entries(points)) {
    // a press near a placed marker grabs it: step aside by the grab radius (coincident markers in a side view)
    const at = await page.evaluate(([m, p, placed]) => {
      const { state, stage } = window.celproxyAnnotate;
      state.setMarker(state.markers.indexOf(m));
      const step = 12 / stage.scale;
      const q = [...p];
      while (placed.some((r) => Math.hypot(r[0] - q[0], r[1] - q[1]) < step)) q[0] += step;
      return { screen: stage.toScreen(q), image: q };
    }, [m, p, placed]);
    await page.mouse.click(box.x + at.screen[0], box.y + at.screen[1]);
    placed.push(at.image);
    result.clicked[m] = at.image;
  }
  await page.waitForFunction(idle, null, { timeout: 15000 });
  await page.keyboard.press('g');
  await page.waitForFunction(() => /Suggested \d+ markers/.test(document.getElementById('message').textContent), null, { timeout: 60000 });
  result.suggestMessage = await page.textContent('#message');
  if (shot) {  // a look at the suggestions, for whoever runs it by hand
    await page.evaluate((f) => window.celproxyAnnotate.state.setFrame(f), accept + 1);
    await page.waitForTimeout(300);
    await page.screenshot({ path: shot });
  }
  await page.evaluate((f) => window.celproxyAnnotate.state.setFrame(f), accept);
  await page.keyboard.press('Enter');
  await page.waitForFunction(() => document.body.dataset.accepted === '1', null, { timeout: 15000 });
  await page.waitForFunction(idle, null, { timeout: 15000 });
  result.acceptMessage = await page.textContent('#message');
  result.status = await page.evaluate((f) => window.celproxyAnnotate.state.markers.map((m) => window.celproxyAnnotate.state.status(f + 1, m)), accept);
}, { viewport: { width: 1400, height: 1000 } });
