// The committed bundle (crates/nape-report/assets/viewer.js, which nape-report embeds) is
// what viewer/build.mjs makes from viewer/src with the locked three.js and esbuild: it fails
// when a source or package-lock.json changed without `npm --prefix viewer run build`.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { bundle, OUT } from '../build.mjs';

test('the committed viewer bundle is up to date', async () => {
  const lock = JSON.parse(readFileSync(new URL('../package-lock.json', import.meta.url)));
  const committed = readFileSync(OUT, 'utf8');
  const three = lock.packages['node_modules/three'].version;
  const esbuild = lock.packages['node_modules/esbuild'].version;
  assert.ok(
    committed.startsWith(`/* nape viewer bundle: three ${three}, esbuild ${esbuild};`),
    `${OUT} names the versions package-lock.json locks`,
  );
  const fresh = await bundle();
  assert.ok(fresh === committed, `${OUT} is stale: rebuild it with \`npm --prefix viewer run build\``);
});
