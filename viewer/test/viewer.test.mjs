// The viewer in Debian's headless Chromium (docs/report.md, "The viewer"): for every report
// directory in NAPE_VIEWER_REPORTS (':'-separated; each holds the viewer.html nape-report
// wrote), open viewer.html from disk and check that it loads without console errors or
// requests off the disk, that the frame counter advances while playing and stops on pause,
// that the timeline and the skin toggle work, and that a screenshot shows the neck: enough
// drawn pixels in the middle of each view, the physics skin's colour on the left and the LBS
// skin's blue on the right. The screenshot is kept as <report>/viewer.png. Every glb the
// page embeds is checked first with the Khronos glTF-Validator (0 errors).

import { test } from 'node:test';
import assert from 'node:assert/strict';
import { existsSync, readFileSync, writeFileSync } from 'node:fs';
import { join, resolve } from 'node:path';
import { pathToFileURL } from 'node:url';
import puppeteer from 'puppeteer-core';
import { PNG } from 'pngjs';
import validator from 'gltf-validator';

const CHROMIUM = process.env.CHROMIUM ?? '/usr/bin/chromium';
// Software WebGL: ANGLE on SwiftShader (no GPU, no display).
const ARGS = ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
  '--window-size=1280,720'];
const VIEWPORT = { width: 1280, height: 720 };

const reports = (process.env.NAPE_VIEWER_REPORTS ?? '').split(':').filter(Boolean);

/** HSV of an RGB pixel: hue in degrees, saturation and value in 0..1. */
function hsv(r, g, b) {
  const max = Math.max(r, g, b);
  const min = Math.min(r, g, b);
  const d = max - min;
  let h = 0;
  if (d > 0) {
    if (max === r) h = ((g - b) / d) % 6;
    else if (max === g) h = (b - r) / d + 2;
    else h = (r - g) / d + 4;
    h = (h * 60 + 360) % 360;
  }
  return { h, s: max ? d / max : 0, v: max / 255 };
}

/** Pixel classes of a region of a decoded PNG: drawn (not background), skin tone, blue. */
function classify(png, x0, y0, x1, y1) {
  const bg = [0xf4, 0xf4, 0xf4];
  let total = 0;
  let drawn = 0;
  let skin = 0;
  let blue = 0;
  for (let y = y0; y < y1; y++) {
    for (let x = x0; x < x1; x++) {
      const i = (y * png.width + x) * 4;
      const [r, g, b] = [png.data[i], png.data[i + 1], png.data[i + 2]];
      total++;
      if (Math.abs(r - bg[0]) + Math.abs(g - bg[1]) + Math.abs(b - bg[2]) > 24) drawn++;
      const c = hsv(r, g, b);
      if (c.h >= 12 && c.h <= 40 && c.s >= 0.2 && c.s <= 0.75 && c.v >= 0.35) skin++;
      if (c.h >= 200 && c.h <= 235 && c.s >= 0.2 && c.v >= 0.3) blue++;
    }
  }
  return { drawn: drawn / total, skin: skin / total, blue: blue / total };
}

/** The frame counter as [frame, frames]. */
async function frame(page) {
  const t = await page.$eval('#frame', (e) => e.textContent);
  const m = /^(\d+) \/ (\d+)$/.exec(t.trim());
  assert.ok(m, `#frame reads "${t}"`);
  return [Number(m[1]), Number(m[2])];
}

/** Screenshot of the 3-D view, decoded. */
async function shot(page) {
  const el = await page.$('#view');
  return PNG.sync.read(Buffer.from(await el.screenshot()));
}

test('NAPE_VIEWER_REPORTS names report directories with a viewer.html', () => {
  assert.ok(reports.length > 0, 'set NAPE_VIEWER_REPORTS (scripts/test.sh does)');
  for (const r of reports) assert.ok(existsSync(join(r, 'viewer.html')), `${r}/viewer.html`);
});

/** The scenes viewer.html lists (its `#nape-scenes` JSON). */
function listedScenes(dir) {
  const html = readFileSync(join(dir, 'viewer.html'), 'utf8');
  const m = /<script id="nape-scenes" type="application\/json">(.*?)<\/script>/s.exec(html);
  assert.ok(m, `${dir}/viewer.html has its scene list`);
  return JSON.parse(m[1]);
}

for (const dir of reports) {
  test(`the glb files embedded in ${dir} are valid glTF`, { timeout: 240_000 }, async () => {
    const withData = listedScenes(dir).filter((s) => s.data);
    assert.ok(withData.length > 0, 'at least one scene has motion');
    for (const s of withData) {
      const script = readFileSync(join(dir, s.data), 'utf8');
      const m = /^napeViewerData\(("[^"]*"), "([A-Za-z0-9+/=]*)"\);\n$/.exec(script);
      assert.ok(m, `${s.data} is a napeViewerData(...) call`);
      assert.equal(JSON.parse(m[1]), s.name);
      const bytes = new Uint8Array(Buffer.from(m[2], 'base64'));
      assert.equal(bytes.length, s.bytes, `${s.data}: size`);
      const report = await validator.validateBytes(bytes, { maxIssues: 10 });
      assert.equal(report.issues.numErrors, 0,
        `${s.name}: ${JSON.stringify(report.issues.messages)}`);
    }
  });

  test(`viewer.html in ${dir} plays in headless Chromium`, { timeout: 240_000 }, async (t) => {
    const browser = await puppeteer.launch({
      executablePath: CHROMIUM, headless: true, args: ARGS, defaultViewport: VIEWPORT,
    });
    try {
      const page = await browser.newPage();
      const errors = [];
      const offDisk = [];
      page.on('console', (m) => {
        if (m.type() === 'error') errors.push(`console: ${m.text()}`);
      });
      let failed;
      const pageFailed = new Promise((_, reject) => { failed = reject; });
      page.on('pageerror', (e) => {
        errors.push(`page: ${e.message}`);
        failed(new Error(`the page threw: ${e.message}`));
      });
      page.on('requestfailed', (r) => errors.push(`request failed: ${r.url()} ${r.failure()?.errorText}`));
      page.on('request', (r) => {
        if (!/^(file|data|blob):/.test(r.url())) offDisk.push(r.url());
      });
      const url = pathToFileURL(resolve(dir, 'viewer.html')).href;
      const started = Date.now();
      await page.goto(url, { waitUntil: 'load' });
      await Promise.race([pageFailed, page.waitForFunction(
        () => ['ready', 'error', 'empty'].includes(document.body.dataset.state),
        { timeout: 180_000 },
      )]);
      const state = await page.$eval('body', (b) => b.dataset.state);
      const line = await page.$eval('#status', (e) => e.textContent);
      assert.equal(state, 'ready', `the page says: ${line}`);
      t.diagnostic(`ready after ${((Date.now() - started) / 1000).toFixed(1)} s: ${line}`);
      const webgl2 = await page.evaluate(() => !!document.createElement('canvas').getContext('webgl2'));
      assert.ok(webgl2, 'WebGL 2 is available');

      // Playing: the counter advances (it loops, so look for a step forward between samples).
      const seen = [];
      for (let k = 0; k < 6; k++) {
        seen.push((await frame(page))[0]);
        await new Promise((r) => setTimeout(r, 400));
      }
      const frames = (await frame(page))[1];
      assert.ok(frames > 1, `${frames} frames`);
      assert.ok(seen.some((f, i) => i > 0 && f > seen[i - 1]), `frame counter while playing: ${seen}`);

      // Paused: it stays.
      await page.click('#play');
      const held = (await frame(page))[0];
      await new Promise((r) => setTimeout(r, 800));
      assert.equal((await frame(page))[0], held, 'the counter stops on pause');

      // The timeline: the last frame, then the middle one for the screenshot.
      const seek = (i) => page.$eval('#timeline', (e, v) => {
        e.value = String(v);
        e.dispatchEvent(new Event('input'));
      }, i);
      await seek(frames - 1);
      assert.deepEqual(await frame(page), [frames, frames]);
      await seek(Math.floor(frames / 2));
      assert.equal((await frame(page))[0], Math.floor(frames / 2) + 1);
      await new Promise((r) => setTimeout(r, 500));

      const png = await shot(page);
      const { width: w, height: h } = png;
      const half = Math.floor(w / 2);
      // The middle of each view (physics left, LBS right).
      const left = classify(png, Math.floor(half * 0.25), Math.floor(h * 0.2), Math.floor(half * 0.75), Math.floor(h * 0.8));
      const right = classify(png, half + Math.floor(half * 0.25), Math.floor(h * 0.2), half + Math.floor(half * 0.75), Math.floor(h * 0.8));
      const msg = `left ${JSON.stringify(left)}, right ${JSON.stringify(right)}`;
      t.diagnostic(`pixel fractions in the middle of each view: ${msg}`);
      assert.ok(left.drawn > 0.15 && right.drawn > 0.15, `the neck fills the middle: ${msg}`);
      assert.ok(left.skin > 0.05, `physics skin colour on the left: ${msg}`);
      assert.ok(right.blue > 0.05 && right.blue > 4 * left.blue, `LBS blue on the right: ${msg}`);
      writeFileSync(join(dir, 'viewer.png'), await page.screenshot());

      // The skin toggle hides both skins.
      await page.click('#layer-skin');
      await page.click('#layer-skin_lbs');
      await new Promise((r) => setTimeout(r, 300));
      const b = classify(await shot(page), Math.floor(half * 0.25), Math.floor(h * 0.2), Math.floor(half * 0.75), Math.floor(h * 0.8));
      t.diagnostic(`without the skins, left: ${JSON.stringify(b)}`);
      assert.ok(b.skin < left.skin / 4, `without the skins: ${JSON.stringify(b)} against ${msg}`);
      assert.ok(b.drawn > 0.02, `bones and muscles remain: ${JSON.stringify(b)}`);

      // The scene picker: the last scene with motion loads, then the first again (kept).
      const scenes = listedScenes(dir).filter((s) => s.data);
      if (scenes.length > 1) {
        for (const { name } of [scenes[scenes.length - 1], scenes[0]]) {
          await page.select('#scene', name);
          await page.waitForFunction(
            (n) => document.body.dataset.state !== 'loading' &&
              document.getElementById('status').textContent.startsWith(`${n}:`),
            { timeout: 120_000 }, name,
          );
          const status = await page.$eval('#status', (e) => e.textContent);
          assert.equal(await page.$eval('body', (e) => e.dataset.state), 'ready', status);
          t.diagnostic(`picked ${status}`);
        }
      }

      assert.deepEqual(errors, [], 'no console errors or failed requests');
      assert.deepEqual(offDisk, [], 'every request is to the disk');
    } finally {
      await browser.close();
    }
  });
}
