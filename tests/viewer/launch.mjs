// SPDX-License-Identifier: MIT
// Shared by the headless-Chromium probes (viewer_probe.mjs, plot_probe.mjs): the failure line they print and the
// launch of Debian's /usr/bin/chromium (or $EARSHOT_CHROMIUM) through playwright-core from viewer/node_modules,
// with the flags that give software WebGL as root in a container (no sandbox, SwiftShader, no /dev/shm use).
import { createRequire } from 'node:module';
import { existsSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import path from 'node:path';

const here = path.dirname(fileURLToPath(import.meta.url));
const require = createRequire(path.join(here, '..', '..', 'viewer', 'package.json'));

export const fail = (msg) => { console.log(JSON.stringify({ ok: false, error: msg })); process.exit(1); };

export async function launch_chromium() {
  const chromium_path = process.env.EARSHOT_CHROMIUM || '/usr/bin/chromium';
  if (!existsSync(chromium_path)) fail(`chromium not found at ${chromium_path} (scripts/setup.sh full installs it)`);
  let chromium;
  try { ({ chromium } = require('playwright-core')); } catch (e) { fail(`playwright-core missing in viewer/node_modules (run scripts/setup.sh): ${e}`); }
  return chromium.launch({ executablePath: chromium_path,
    args: ['--no-sandbox', '--disable-dev-shm-usage', '--enable-unsafe-swiftshader', '--use-angle=swiftshader'] });
}
