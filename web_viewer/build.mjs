// Builds the viewer: the protocol's TypeScript from fusion.fbs (flatc --ts, the build's own
// flatc, so it always matches the schema), then one esbuild bundle (no CDN, no inline scripts)
// with the page and its stylesheet, into OUT/dist.
//
//   node build.mjs --out DIR [--flatc PATH] [--schema PATH]
import { build } from 'esbuild';
import { execFileSync } from 'node:child_process';
import { copyFileSync, mkdirSync, rmSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
const arg = (name, fallback) => {
  const i = process.argv.indexOf(name);
  return i > 0 ? process.argv[i + 1] : fallback;
};
const out = resolve(arg('--out', join(here, '..', 'build', 'web_viewer')));
const flatc = arg('--flatc', 'flatc');
const schema = resolve(arg('--schema', join(here, '..', 'protocol', 'fusion.fbs')));

const gen = join(out, 'gen');
rmSync(gen, { recursive: true, force: true });
execFileSync(flatc, ['--ts', '-o', gen, schema], { stdio: 'inherit' });

const dist = join(out, 'dist');
rmSync(dist, { recursive: true, force: true });
mkdirSync(dist, { recursive: true });
await build({
  entryPoints: { viewer: join(here, 'src', 'boot.ts') },
  bundle: true,
  splitting: true,
  format: 'esm',
  outdir: dist,
  chunkNames: 'chunks/[name]-[hash]',
  alias: { 'fusion-wire': join(gen, 'fusion_generated.ts') },
  nodePaths: [join(here, 'node_modules')],  // the generated files live outside this folder
  minify: true,
  target: 'es2022',
  logLevel: 'warning',
});
for (const f of ['index.html', 'viewer.css']) copyFileSync(join(here, 'src', f), join(dist, f));
console.log(`web_viewer: built ${dist}`);
