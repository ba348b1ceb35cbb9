// The fusion viewer: connects to fusion-serve over WebSocket (subprotocol fusion.v1), lists and
// watches sessions, and draws each streamed body; plays recordings without a service; and, in a
// WebXR headset, is itself the VR client (xr.ts).
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { BodyView } from './body';
import { fetchMesh, MeshData, MeshView } from './mesh';
import { HEAD } from './skeleton';
import { decode, encodeSubscribe, Pose, PROTOCOL, readRecording, SessionInfo } from './wire';
import { setUpXr } from './xr';

const COLORS = [0xe08a3c, 0x4aa3df, 0x7cc46d, 0xc77dd6];

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;
const canvas = $<HTMLCanvasElement>('view');
const statusEl = $('status'), statsEl = $('stats');
const sessionsEl = $<HTMLSelectElement>('sessions');

// Scene: ground with a grid, a sky light and a shadow-casting sun.
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
renderer.shadowMap.enabled = true;
renderer.xr.enabled = true;
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x1d2127);
const camera = new THREE.PerspectiveCamera(50, 1, 0.05, 100);
camera.position.set(2.2, 1.6, 3.2);
const controls = new OrbitControls(camera, canvas);
controls.target.set(0, 0.9, 0);
controls.update();
scene.add(new THREE.HemisphereLight(0xdde6f0, 0x30343a, 1.2));
const sun = new THREE.DirectionalLight(0xffffff, 2.0);
sun.position.set(3, 6, 2);
sun.castShadow = true;
sun.shadow.mapSize.set(1024, 1024);
Object.assign(sun.shadow.camera, { left: -4, right: 4, top: 4, bottom: -4 });
scene.add(sun);
const ground = new THREE.Mesh(new THREE.PlaneGeometry(40, 40),
                              new THREE.MeshStandardMaterial({ color: 0x2a2f36, roughness: 1 }));
ground.rotation.x = -Math.PI / 2;
ground.receiveShadow = true;
scene.add(ground);
scene.add(new THREE.GridHelper(40, 80, 0x56606c, 0x3a424c));

function resize(): void {
  renderer.setSize(window.innerWidth, window.innerHeight, false);
  camera.aspect = window.innerWidth / Math.max(1, window.innerHeight);
  camera.updateProjectionMatrix();
}
window.addEventListener('resize', resize);
resize();

// The user's own body when the service has one (fusion-serve --smplx), else capsules.
let meshData: MeshData | null = null;
if (location.protocol !== 'file:') {
  const base = serviceUrl().replace(/^ws/, 'http').replace(/\/?$/, '/');
  void fetchMesh(`${base}body`).then((m) => {
    meshData = m;
    statsEl.dataset.mesh = m ? String(m.vertices.length / 3) : '0';
    // Bodies drawn before the mesh came are drawn again with it.
    if (m) for (const id of [...bodies.keys()]) drop(id);
  });
}

// Bodies by session; the newest pose of each waits here for the next frame drawn.
const bodies = new Map<string, BodyView | MeshView>();
const latest = new Map<string, Pose>();
let paused = false;
let poses = 0, bad = 0, lastPose: Pose | null = null;
const arrivals: number[] = [];
let sessions: SessionInfo[] = [];
let watched = '';  // '' = all
let playing = false;

function take(pose: Pose): void {
  poses++;
  lastPose = pose;
  const now = performance.now();
  arrivals.push(now);
  while (arrivals.length && arrivals[0] < now - 1000) arrivals.shift();
  if (!paused && (watched === '' || pose.session === watched)) latest.set(pose.session, pose);
}

function body(session: string): BodyView | MeshView {
  let b = bodies.get(session);
  if (!b) {
    const color = COLORS[bodies.size % COLORS.length];
    b = meshData ? new MeshView(meshData, color) : new BodyView(color);
    bodies.set(session, b);
    scene.add(b.group);
  }
  return b;
}

function showSessions(list: SessionInfo[]): void {
  sessions = list;
  const keep = watched;
  sessionsEl.replaceChildren(new Option('all sessions', ''));
  for (const s of list) sessionsEl.add(new Option(`${s.session} (${s.clientName})`, s.session));
  sessionsEl.value = list.some((s) => s.session === keep) ? keep : '';
  // Bodies of sessions that closed go away.
  for (const id of [...bodies.keys()])
    if (!list.some((s) => s.session === id) && !playing) drop(id);
}

function drop(id: string): void {
  const b = bodies.get(id);
  if (!b) return;
  scene.remove(b.group);
  b.dispose();
  bodies.delete(id);
  latest.delete(id);
}

// The watcher connection, reconnecting whenever the service goes away.
let socket: WebSocket | null = null;
let moving = false;
function serviceUrl(): string {
  const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
  return new URLSearchParams(location.search).get('service') ?? `${scheme}://${location.host}/`;
}
function connect(): void {
  if (location.protocol === 'file:') {
    statusEl.textContent = 'no service (opened from a file): open a recording';
    return;
  }
  const ws = new WebSocket(serviceUrl(), PROTOCOL);
  ws.binaryType = 'arraybuffer';
  socket = ws;
  ws.onopen = () => {
    if (!playing) statusEl.textContent = `connected to ${serviceUrl()}`;
    statusEl.classList.remove('gone');
    ws.send(encodeSubscribe(watched ? [watched] : []));
  };
  ws.onmessage = (e) => {
    if (!(e.data instanceof ArrayBuffer)) { bad++; return; }
    const m = decode(new Uint8Array(e.data));
    if (m.kind === 'pose') { if (!playing) take(m.pose); }
    else if (m.kind === 'sessions') showSessions(m.sessions);
    else if (m.kind === 'error') console.warn(`service: ${m.text}`);
    else if (m.kind === 'close' && m.reconnect) { moving = true; ws.close(); }
    else if (m.kind === 'bad') bad++;
  };
  ws.onclose = () => {
    if (socket === ws) socket = null;
    if (!playing) statusEl.textContent = 'the service is gone: reconnecting';
    statusEl.classList.add('gone');
    // A draining instance asked us to move: at once (the balancer sends us to another one).
    setTimeout(connect, moving ? 0 : 1000);
    moving = false;
  };
  ws.onerror = () => ws.close();
}
connect();
// For tests and the console: the page's own encoder.
(window as unknown as { fusionViewer: object }).fusionViewer = { encodeSubscribe };

sessionsEl.addEventListener('change', () => {
  watched = sessionsEl.value;
  latest.clear();
  for (const [id, b] of bodies) b.group.visible = watched === '' || id === watched;
  socket?.send(encodeSubscribe(watched ? [watched] : []));
});
$('pause').addEventListener('click', () => {
  paused = !paused;
  $('pause').textContent = paused ? 'play' : 'pause';
});

// A recording plays at its own pace, in a loop, until another is opened.
$<HTMLInputElement>('recording').addEventListener('change', async (e) => {
  const file = (e.target as HTMLInputElement).files?.[0];
  if (!file) return;
  try {
    const records = readRecording(await file.arrayBuffer());
    if (records.length === 0) throw new Error('no poses in it');
    playing = true;
    statusEl.textContent = `playing ${file.name} (${records.length} poses)`;
    const t0 = performance.now(), r0 = records[0].timeUs;
    const span = (records[records.length - 1].timeUs - r0) / 1000 + 1;
    let i = 0;
    const step = () => {
      const t = (performance.now() - t0) % span;
      if (t < (records[Math.max(0, i - 1)].timeUs - r0) / 1000) i = 0;  // looped
      while (i < records.length && (records[i].timeUs - r0) / 1000 <= t) take(records[i++].pose);
      if (playing) requestAnimationFrame(step);
    };
    step();
  } catch (err) {
    statusEl.textContent = `cannot play ${file.name}: ${String(err)}`;
  }
});

function hud(): void {
  const name = lastPose ? lastPose.session : '-';
  const info = sessions.find((s) => s.session === name);
  const client = info?.clientName ?? '';
  statsEl.dataset.poses = String(poses);
  // The height: the pose's own; whether it was estimated, from the session list.
  const height = lastPose && lastPose.bodyHeightM > 0
    ? `, body ${lastPose.bodyHeightM.toFixed(2)} m${info?.heightEstimated ? ' (estimated)' : ''}`
    : '';
  if (lastPose) statsEl.dataset.bodyHeight = lastPose.bodyHeightM.toFixed(3);
  statsEl.textContent = lastPose
    ? `${name}${client ? ` (${client})` : ''}${height}: ${poses} poses, ${arrivals.length} Hz, ` +
      `correction ${(lastPose.correctUs / 1000).toFixed(2)} ms, window ${(lastPose.windowAgeUs / 1000).toFixed(0)} ms old, ` +
      `${lastPose.steps} steps/tick${bad ? `, ${bad} bad messages` : ''}`
    : `no poses yet${bad ? ` (${bad} bad messages)` : ''}`;
}

const xr = setUpXr(renderer, $('enter-vr'), $('xr'), serviceUrl, (pose) => take(pose));
renderer.setAnimationLoop((time, frame) => {
  if (frame) xr.onFrame(frame);
  for (const [id, pose] of latest) body(id).show(pose, time);
  latest.clear();
  // Follow the watched body's head with the orbit target, gently.
  if (lastPose && !renderer.xr.isPresenting) {
    const h = new THREE.Vector3().fromArray(lastPose.joints, 3 * HEAD);
    controls.target.lerp(new THREE.Vector3(h.x, 0.9, h.z), 0.05);
    controls.update();
  }
  hud();
  renderer.render(scene, camera);
});
