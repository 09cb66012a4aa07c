// The page refuses a lost update (issue 15, item 5): another program changes the drawing on disk, the
// page's next save is refused (409) with a message that offers reload or overwrite; overwrite writes
// the page's drawing. Usage: node tests/browser/conflict_e2e.mjs URL DRAWING_JSON
// Prints one JSON object (the message shown, the console problems); exits 1 on any failure.
import { runPage } from './launch.mjs';
import fs from 'node:fs';

const [url, drawingPath] = process.argv.slice(2);
await runPage(url, async (page, result) => {
  // another program edits the file
  const doc = JSON.parse(fs.readFileSync(drawingPath, 'utf8'));
  doc.frames[5].points.pelvis = [11, 22];
  fs.writeFileSync(drawingPath, JSON.stringify(doc));

  // the page's edit: a click places the current marker on frame 0
  const box = await page.$eval('#canvas', (c) => { const r = c.getBoundingClientRect(); return [r.left + r.width / 2, r.top + r.height / 2]; });
  await page.mouse.click(box[0] - 40, box[1] + 20);
  await page.waitForSelector('#conflict:not([hidden])', { timeout: 10000 });
  result.message = await page.$eval('#conflict-text', (e) => e.textContent);
  result.saveState = await page.$eval('#save-state', (e) => e.dataset.state);
  result.onDiskAfterRefusal = JSON.parse(fs.readFileSync(drawingPath, 'utf8')).frames[5].points.pelvis;

  await page.click('#conflict-overwrite');
  await page.waitForFunction(() => document.getElementById('save-state').dataset.state === 'saved', null, { timeout: 10000 });
  result.conflictHidden = await page.$eval('#conflict', (e) => e.hidden);
  result.pagePelvis0 = await page.evaluate(() => window.celproxyAnnotate.state.doc.frames[0].points.pelvis);
}, { ignore: (text) => text.includes('409') });
