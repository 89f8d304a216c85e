// SPDX-License-Identifier: MIT
// Loads the earshot viewer in headless Chromium (Debian's /usr/bin/chromium, driven by playwright-core from
// viewer/node_modules), watches window.earshot for a while and prints one JSON object of what the page saw.
// Usage: node viewer_probe.mjs URL SCREENSHOT.png [watch_seconds]
// Used by tests/integration/test_viewer.cpp, which makes the assertions.
import { fail, launch_chromium } from './launch.mjs';

const [url, shot, watch_s = '3'] = process.argv.slice(2);

const browser = await launch_chromium();
try {
  const page = await browser.newPage({ viewport: { width: 1000, height: 700 } });
  const console_errors = [];
  page.on('console', (m) => { if (m.type() === 'error') console_errors.push(m.text()); });
  page.on('pageerror', (e) => console_errors.push(String(e)));
  await page.goto(url);
  await page.waitForFunction(() => window.earshot && window.earshot.frames_received >= 20, null, { timeout: 20000 });
  const a = await page.evaluate(() => ({ n: window.earshot.frames_received, f: window.earshot.last_frame, t: performance.now() }));
  await page.waitForTimeout(Number(watch_s) * 1000);
  const b = await page.evaluate(() => ({ n: window.earshot.frames_received, f: window.earshot.last_frame, t: performance.now() }));
  const s = await page.evaluate(() => JSON.parse(JSON.stringify(window.earshot)));
  await page.screenshot({ path: shot });
  console.log(JSON.stringify({ ok: true, rate_fps: ((b.n - a.n) * 1000) / (b.t - a.t), window_frames_received: b.n - a.n,
    window_frames_sent: b.f - a.f, state: s, console_errors }));
} catch (e) {
  fail(String(e));
} finally {
  await browser.close();
}
