// A drawing whose images lie outside the served folder shows its frames (issue 17, item 2), and a listed
// image that is refused says which and why. Usage: node tests/browser/outside_e2e.mjs URL
// Prints one JSON object (what each frame's image did, the console problems); exits 1 on any failure.
import { runPage } from './launch.mjs';

const [url] = process.argv.slice(2);
await runPage(url, async (page, result) => {
  // frame 0: an image outside the folder, allow-listed; frame 1: a listed link, refused
  for (const i of [0, 1]) {
    await page.evaluate((k) => window.celproxyAnnotate.stage.image(k), i);
  }
  await page.waitForFunction(() => {
    const st = window.celproxyAnnotate.stage;
    const a = st.image(0), b = st.image(1);
    return (a.dataset.ready || a.dataset.failed) && (b.dataset.ready || b.dataset.failed);
  }, null, { timeout: 15000 });
  result.frames = await page.evaluate(() => [0, 1].map((k) => {
    const img = window.celproxyAnnotate.stage.image(k);
    return { ready: !!img.dataset.ready, failed: img.dataset.failed || null, width: img.naturalWidth };
  }));
}, { viewport: { width: 1200, height: 800 } });
