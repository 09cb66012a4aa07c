// Debian's chromium, headless, for the browser tests (playwright-core never downloads a browser).
import { chromium } from 'playwright-core';

const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';
const ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync'];

export function launch() {
  return chromium.launch({ executablePath: CHROMIUM, args: ARGS, headless: true });
}

// One browser script's frame: open URL in a new page (waiting for the app to be ready), run
// `body(page, result)`, then print `result` as one JSON line, with the console errors in
// result.console and any exception in result.error; exit 1 on either. `ignore(text)` drops console
// errors the script expects (a refused save's 409).
export async function runPage(url, body, { viewport = { width: 1400, height: 860 }, ignore = () => false } = {}) {
  const problems = [];
  const result = { console: problems };
  const browser = await launch();
  try {
    const page = await browser.newPage({ viewport });
    page.on('console', (m) => { if (m.type() === 'error' && !ignore(m.text())) problems.push(`console: ${m.text()}`); });
    page.on('pageerror', (e) => problems.push(`pageerror: ${e.message}`));
    await page.goto(url);
    await page.waitForSelector('body[data-ready="1"]', { timeout: 20000 });
    await body(page, result);
  } catch (err) {
    result.error = String(err && err.stack || err);
  }
  console.log(JSON.stringify(result));
  await browser.close();
  process.exit(result.error || problems.length ? 1 : 0);
}
