// SPDX-License-Identifier: MIT
// Loads the earshot viewer in headless Chromium (Debian's /usr/bin/chromium, driven by playwright-core from
// viewer/node_modules), watches window.earshot for a while and prints one JSON object of what the page saw.
// Usage: node viewer_probe.mjs URL SCREENSHOT.png [watch_seconds]
// Used by tests/integration/test_viewer.cpp, which makes the assertions.
import { createRequire } from 'node:module';
import { existsSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import path from 'node:path';

const here = path.dirname(fileURLToPath(import.meta.url));
const require = createRequire(path.join(here, '..', '..', 'viewer', 'package.json'));
const chromium_path = process.env.EARSHOT_CHROMIUM || '/usr/bin/chromium';
const [url, shot, watch_s = '3'] = process.argv.slice(2);
const fail = (msg) => { console.log(JSON.stringify({ ok: false, error: msg })); process.exit(1); };
if (!existsSync(chromium_path)) fail(`chromium not found at ${chromium_path} (scripts/setup.sh full installs it)`);
let chromium;
try { ({ chromium } = require('playwright-core')); } catch (e) { fail(`playwright-core missing in viewer/node_modules (run scripts/setup.sh): ${e}`); }

const browser = await chromium.launch({ executablePath: chromium_path,
  args: ['--no-sandbox', '--disable-dev-shm-usage', '--enable-unsafe-swiftshader', '--use-angle=swiftshader'] });
try {
  const page = await browser.newPage({ viewport: { width: 1000, height: 700 } });
  const console_errors = [];
  page.on('console', (m) => { if (m.type() === 'error') console_errors.push(m.text()); });
  page.on('pageerror', (e) => console_errors.push(String(e)));
  await page.goto(url);
  await page.waitForFunction(() => window.earshot && window.earshot.frames_received >= 20, null, { timeout: 20000 });
  const a = await page.evaluate(() => ({ n: window.earshot.frames_received, t: performance.now() }));
  await page.waitForTimeout(Number(watch_s) * 1000);
  const b = await page.evaluate(() => ({ n: window.earshot.frames_received, t: performance.now() }));
  const s = await page.evaluate(() => JSON.parse(JSON.stringify(window.earshot)));
  await page.screenshot({ path: shot });
  console.log(JSON.stringify({ ok: true, rate_fps: ((b.n - a.n) * 1000) / (b.t - a.t), state: s, console_errors }));
} catch (e) {
  fail(String(e));
} finally {
  await browser.close();
}
