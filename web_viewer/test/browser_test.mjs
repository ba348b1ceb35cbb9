// The viewer in a real browser (Debian's Chromium through playwright-core), against a real
// fusion-serve fed by fusion-replay:
//   1. the page connects, the HUD's pose count grows, the canvas holds body pixels, and two
//      screenshots a second apart differ;
//   2. WebXR client mode with an emulated Quest 3 (IWER, hand tracking): the emulated head and
//      hand joints reach the service as tracker frames and bodies come back;
//   3. with --smplx, a second service answering on that SMPL-X body: the page fetches its mesh
//      once (/body), draws it skinned instead of capsules, and its pixels appear and move.
// Fails with the browser's console log. Writes the first screenshot to --screenshot and the
// mesh's to --mesh-screenshot.
//
//   node test/browser_test.mjs --bin BUILD/bin --web-root DIR --clip FILE.bvh [--screenshot F]
//                              [--smplx FILE.npz [--smplx-config CONFIG.json]
//                               [--mesh-screenshot F]]
import { chromium } from 'playwright-core';
import { spawn } from 'node:child_process';
import { copyFileSync, mkdtempSync, writeFileSync } from 'node:fs';
import { createServer } from 'node:net';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

const arg = (name, fallback) => {
  const i = process.argv.indexOf(name);
  return i > 0 ? process.argv[i + 1] : fallback;
};
const bin = arg('--bin');
const webRoot = arg('--web-root');
const clip = arg('--clip');
const screenshotPath = arg('--screenshot');
const browserPath = arg('--chromium', '/usr/bin/chromium');
const smplx = arg('--smplx');
const meshScreenshotPath = arg('--mesh-screenshot');
const smplxConfig = arg('--smplx-config');

const freePort = () => new Promise((ok) => {
  const s = createServer();
  s.listen(0, '127.0.0.1', () => { const p = s.address().port; s.close(() => ok(p)); });
});
const sleep = (ms) => new Promise((ok) => setTimeout(ok, ms));

const children = [];
const consoleLog = [];
let browser;
async function fail(message) {
  console.error(`browser test FAILED: ${message}`);
  console.error('--- browser console ---');
  for (const line of consoleLog) console.error(line);
  await browser?.close().catch(() => {});
  for (const c of children) c.kill('SIGTERM');
  process.exit(1);
}

// fusion-serve on free loopback ports, ready; returns its ports.
async function startService(extra = []) {
  const [zin, zout, http] = [await freePort(), await freePort(), await freePort()];
  const log = [];
  const serve = spawn(join(bin, 'fusion-serve'), [
    '--zmq-in', `tcp://127.0.0.1:${zin}`, '--zmq-out', `tcp://127.0.0.1:${zout}`,
    '--http', `127.0.0.1:${http}`, '--web-root', webRoot, ...extra,
  ]);
  children.push(serve);
  serve.stderr.on('data', (d) => log.push(String(d)));
  for (let i = 0; i < 100 && !log.join('').includes('ready: open'); ++i) await sleep(200);
  if (!log.join('').includes('ready: open')) await fail(`fusion-serve did not start:\n${log.join('')}`);
  return { zin, zout, http };
}

// The body's pixels (#e08a3c, the first body's colour) on the page's canvas.
const countBodyPixels = (page) => page.evaluate(() => {
  const c = document.getElementById('view');
  const copy = document.createElement('canvas');
  copy.width = c.width; copy.height = c.height;
  const g = copy.getContext('2d');
  g.drawImage(c, 0, 0);
  const d = g.getImageData(0, 0, copy.width, copy.height).data;
  let n = 0;
  for (let i = 0; i < d.length; i += 4) {
    const [r, gg, b] = [d[i], d[i + 1], d[i + 2]];
    if (r > 120 && r > gg + 25 && gg > b + 15) n++;  // orange-ish, lit or shaded
  }
  return n;
});

const { zin, http } = await startService();

const out = mkdtempSync(join(tmpdir(), 'fusion-browser-'));
const replay = spawn(join(bin, 'fusion-replay'), [
  '--source', clip, '--endpoint', `tcp://127.0.0.1:${zin}`, '--rate', '60', '--seconds', '40',
  '--body-height', '0',  // no height at SessionOpen: the service estimates it
  '--record', join(out, 'live.fsnrec'), '--out', join(out, 'replay.json'),
]);
children.push(replay);

browser = await chromium.launch({
  executablePath: browserPath,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
         '--enable-unsafe-swiftshader', '--use-gl=angle', '--use-angle=swiftshader'],
});
const context = await browser.newContext({ viewport: { width: 1280, height: 720 } });
const page = await context.newPage();
page.on('console', (m) => consoleLog.push(`[${m.type()}] ${m.text()}`));
page.on('pageerror', (e) => consoleLog.push(`[pageerror] ${e.message}`));
const url = `http://127.0.0.1:${http}/`;
await page.goto(url);

const posesSeen = () => page.$eval('#stats', (e) => Number(e.dataset.poses));
let first = 0;
for (let i = 0; i < 100 && first < 10; ++i) { await sleep(200); first = await posesSeen(); }
if (first < 10) await fail(`no poses reached the page (HUD: ${await page.textContent('#hud')})`);
await sleep(1000);
const second = await posesSeen();
if (second <= first) await fail(`the HUD's pose count did not grow (${first} -> ${second})`);
// The replay tells no height: the HUD shows the service's estimate.
const hudText = await page.textContent('#stats');
const shownHeight = await page.$eval('#stats', (e) => Number(e.dataset.bodyHeight));
if (!(shownHeight > 1.2 && shownHeight < 2.2) || !/body \d\.\d\d m \(estimated\)/.test(hudText))
  await fail(`the HUD shows no body height (${shownHeight}; HUD: ${hudText})`);

// Body pixels: the first body's colour against the scene, on the canvas itself.
const bodyPixels = await countBodyPixels(page);
if (bodyPixels < 500) await fail(`the canvas holds ${bodyPixels} body pixels (< 500)`);
if (await page.$eval('#stats', (e) => e.dataset.mesh) !== '0')
  await fail('a service without --smplx served a mesh: the capsules should be drawn');
const shotA = await page.screenshot();
await sleep(1000);
const shotB = await page.screenshot();
if (shotA.equals(shotB)) await fail('two screenshots a second apart are identical');
if (screenshotPath) writeFileSync(screenshotPath, shotA);
console.log(`viewer: ${second} poses, ${bodyPixels} body pixels, screenshots differ`);

// Bad input over WebSocket from the page: random bytes and an oversized message each get an
// error on the same connection, which then still answers a Subscribe.
const answers = await page.evaluate(async () => new Promise((resolve) => {
  const ws = new WebSocket(`ws://${location.host}/`, 'fusion.v1');
  ws.binaryType = 'arraybuffer';
  const got = [];
  ws.onmessage = (e) => {
    got.push(new Uint8Array(e.data).length);
    if (got.length === 3) { ws.close(); resolve(got); }
  };
  ws.onopen = () => {
    ws.send(new Uint8Array(300).map((_, i) => (i * 7919) & 255));
    ws.send(new Uint8Array(200 * 1024));
    ws.send(window.fusionViewer.encodeSubscribe([]));  // the page's own encoder
  };
  setTimeout(() => resolve(got), 5000);
}));
if (answers.length < 3) await fail(`bad input over WebSocket: ${answers.length} answers of 3`);
console.log(`websocket bad input: answered ${answers.length} messages on one connection`);

// A recording opened in the page plays without the service's poses.
const recPage = await context.newPage();
recPage.on('pageerror', (e) => consoleLog.push(`[recording pageerror] ${e.message}`));
await recPage.goto(url);
await recPage.waitForFunction(() => document.getElementById('status').textContent.startsWith('connected'),
                              null, { timeout: 15000 }).catch(() => {});
// A snapshot: the replay is still appending to the live file, and a file that changes after it
// was chosen cannot be read by the page.
copyFileSync(join(out, 'live.fsnrec'), join(out, 'snapshot.fsnrec'));
await recPage.setInputFiles('#recording', join(out, 'snapshot.fsnrec'));
try {
  await recPage.waitForFunction(() => document.getElementById('status').textContent.startsWith('playing'),
                                null, { timeout: 20000 });
} catch {
  await fail(`the recording did not play (status: ${await recPage.textContent('#status')})`);
}
const played0 = await recPage.$eval('#stats', (e) => Number(e.dataset.poses));
await sleep(1000);
const played1 = await recPage.$eval('#stats', (e) => Number(e.dataset.poses));
if (played1 <= played0) await fail(`the recording's poses did not advance (${played0} -> ${played1})`);
console.log(`recording: ${played1} poses played`);
await recPage.close();

// 2. WebXR client mode with the emulated headset.
const xrPage = await context.newPage();
xrPage.on('console', (m) => consoleLog.push(`[xr ${m.type()}] ${m.text()}`));
xrPage.on('pageerror', (e) => consoleLog.push(`[xr pageerror] ${e.message}`));
await xrPage.goto(`${url}?emulate`);
try {
  await xrPage.waitForSelector('#enter-vr:not([hidden])', { timeout: 15000 });
} catch {
  await fail('no "Enter VR" button with the emulated headset');
}
await xrPage.click('#enter-vr');
let sent = 0, received = 0;
for (let i = 0; i < 100 && received < 20; ++i) {
  await sleep(200);
  [sent, received] = await xrPage.$eval('#xr', (e) => [Number(e.dataset.sent), Number(e.dataset.received)]);
}
if (sent < 20 || received < 20)
  await fail(`WebXR mode: ${sent} tracker frames sent, ${received} poses back (want >= 20 each)`);
const metrics = await (await fetch(`${url}metrics`)).text();
const framesIn = Number(/^fusion_frames_in_total (\d+)/m.exec(metrics)?.[1] ?? 0);
console.log(`webxr: ${sent} frames sent, ${received} poses back; the service counted ${framesIn} frames in`);

// 3. The user's own SMPL-X body: a second service answering on it, fed by a second replay.
if (smplx) {
  const meshService = await startService(
    ['--smplx', smplx, ...(smplxConfig ? ['--config', smplxConfig] : [])]);
  children.push(spawn(join(bin, 'fusion-replay'), [
    '--source', clip, '--endpoint', `tcp://127.0.0.1:${meshService.zin}`, '--rate', '60',
    '--seconds', '30', '--out', join(out, 'mesh_replay.json'),
  ]));
  const meshPage = await context.newPage();
  meshPage.on('console', (m) => consoleLog.push(`[mesh ${m.type()}] ${m.text()}`));
  meshPage.on('pageerror', (e) => consoleLog.push(`[mesh pageerror] ${e.message}`));
  await meshPage.goto(`http://127.0.0.1:${meshService.http}/`);
  let vertices = 0, meshPoses = 0;
  for (let i = 0; i < 100 && (vertices === 0 || meshPoses < 10); ++i) {
    await sleep(200);
    [vertices, meshPoses] = await meshPage.$eval('#stats',
      (e) => [Number(e.dataset.mesh ?? 0), Number(e.dataset.poses ?? 0)]);
  }
  if (vertices === 0) await fail('the page did not get the service\'s mesh (/body)');
  if (meshPoses < 10) await fail(`no poses reached the mesh page (${meshPoses})`);
  await sleep(500);
  const meshPixels = await countBodyPixels(meshPage);
  if (meshPixels < 200) await fail(`the canvas holds ${meshPixels} mesh pixels (< 200)`);
  const meshA = await meshPage.screenshot();
  await sleep(1000);
  const meshB = await meshPage.screenshot();
  if (meshA.equals(meshB)) await fail('the mesh: two screenshots a second apart are identical');
  if (meshScreenshotPath) writeFileSync(meshScreenshotPath, meshA);
  console.log(`mesh: ${vertices} vertices, ${meshPixels} mesh pixels, screenshots differ`);
}

await browser.close();
for (const c of children) c.kill('SIGTERM');
console.log('browser test: ok');
