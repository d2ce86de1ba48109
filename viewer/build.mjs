// Bundles src/viewer.js with three.js into crates/nape-report/assets/viewer.js, the one
// script report/viewer.html loads (committed, so that building the report needs no npm).
// `node build.mjs` writes it; `node build.mjs --check` exits with 1 when the committed file
// differs from a fresh build (test/bundle.test.mjs runs that check).
import { readFileSync, writeFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import * as esbuild from 'esbuild';

const here = (p) => fileURLToPath(new URL(p, import.meta.url));
export const OUT = here('../crates/nape-report/assets/viewer.js');

const version = (pkg) => JSON.parse(readFileSync(here(`node_modules/${pkg}/package.json`))).version;

/** The bundle as text: a header naming what built it, then three.js and the viewer, minified. */
export async function bundle() {
  const result = await esbuild.build({
    entryPoints: [here('src/viewer.js')],
    bundle: true,
    minify: true,
    format: 'iife',
    target: 'es2020',
    legalComments: 'eof',
    write: false,
    banner: {
      js: `/* nape viewer bundle: three ${version('three')}, esbuild ${version('esbuild')}; ` +
        'generated from viewer/src by `npm --prefix viewer run build`, do not edit */',
    },
  });
  return result.outputFiles[0].text;
}

if (process.argv[1] === fileURLToPath(import.meta.url)) {
  const text = await bundle();
  if (process.argv.includes('--check')) {
    let committed = '';
    try {
      committed = readFileSync(OUT, 'utf8');
    } catch {
      // missing: stale
    }
    if (committed !== text) {
      console.error(`${OUT} is stale: rebuild it with \`npm --prefix viewer run build\``);
      process.exit(1);
    }
    console.log(`${OUT} is up to date (${text.length} bytes)`);
  } else {
    writeFileSync(OUT, text);
    console.log(`${OUT}: ${text.length} bytes`);
  }
}
