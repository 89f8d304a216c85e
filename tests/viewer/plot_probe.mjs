// SPDX-License-Identifier: MIT
// Opens a page written by `earshot plot` in headless Chromium (Debian's /usr/bin/chromium, driven by
// playwright-core from viewer/node_modules) from file:// with no server, rotates the 3-D figure once with the
// mouse, and prints one JSON object: the page's own state (window.earshot_plot), console errors and page errors,
// and whether any request left the page (it must need nothing but itself).
// Usage: node plot_probe.mjs report.html SCREENSHOT.png
//        node plot_probe.mjs --png-ink A.png B.png ...   (decodes each PNG in the browser: size and the share of
//                                                         pixels that are not white)
// Used by tests/integration/test_plot.cpp, which makes the assertions.
import { readFileSync } from 'node:fs';
import { pathToFileURL } from 'node:url';
import path from 'node:path';
import { fail, launch_chromium } from './launch.mjs';

const args = process.argv.slice(2);
const png_ink = args[0] === '--png-ink';
const [page_path, shot] = args;

const browser = await launch_chromium();
try {
  if (png_ink) {
    const page = await browser.newPage();
    const out = {};
    for (const f of args.slice(1)) {
      const url = 'data:image/png;base64,' + readFileSync(f).toString('base64');
      out[f] = await page.evaluate(async (u) => {
        const img = new Image();
        img.src = u;
        try { await img.decode(); } catch (e) { return { decoded: false, error: String(e) }; }
        const c = document.createElement('canvas');
        c.width = img.naturalWidth; c.height = img.naturalHeight;
        const ctx = c.getContext('2d');
        ctx.drawImage(img, 0, 0);
        const d = ctx.getImageData(0, 0, c.width, c.height).data;
        let ink = 0;
        for (let i = 0; i < d.length; i += 4) if (d[i] < 250 || d[i + 1] < 250 || d[i + 2] < 250) ++ink;
        return { decoded: true, width: c.width, height: c.height, ink: ink / (c.width * c.height) };
      }, url);
    }
    console.log(JSON.stringify({ ok: true, png: out }));
    process.exitCode = 0;
  } else {
  const page = await browser.newPage({ viewport: { width: 1100, height: 900 } });
  const console_errors = [], page_errors = [], requests = [];
  page.on('console', (m) => { if (m.type() === 'error' || m.type() === 'warning') console_errors.push(`${m.type()}: ${m.text()}`); });
  page.on('pageerror', (e) => page_errors.push(String(e)));
  page.on('request', (r) => { if (!r.url().startsWith('file:') && !r.url().startsWith('data:')) requests.push(r.url()); });
  const url = pathToFileURL(path.resolve(page_path)).href;
  await page.goto(url);
  await page.waitForFunction(() => window.earshot_plot && window.earshot_plot.ready, null, { timeout: 20000 });
  const before = await page.evaluate(() => JSON.parse(JSON.stringify(window.earshot_plot)));
  // Drag across the 3-D figure: the view turns and every point is still drawn.
  const box = await page.locator('#fig7_trajectory').boundingBox();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await page.mouse.down();
  await page.mouse.move(box.x + box.width / 2 + 120, box.y + box.height / 2 + 40, { steps: 5 });
  await page.mouse.up();
  const after = await page.evaluate(() => JSON.parse(JSON.stringify(window.earshot_plot)));
  const html_has_nan = await page.evaluate(() => document.documentElement.outerHTML.includes('NaN'));
  await page.screenshot({ path: shot, fullPage: true });
  console.log(JSON.stringify({ ok: true, state: before, after, console_errors, page_errors, requests, html_has_nan }));
  }
} catch (e) {
  fail(String(e));
} finally {
  await browser.close();
}
