// The fusion wire protocol in the browser: the FlatBuffers TypeScript flatc generated from
// protocol/fusion.fbs at build time, wrapped into the few messages the viewer uses. There is no
// FlatBuffers verifier in TypeScript: decode() checks the identifier and sizes and turns any
// exception into a 'bad' result, so a malformed message is counted, never thrown.
import * as flatbuffers from 'flatbuffers';
import {
  Close, Envelope, Message, Parts, Pose3, PoseFrame, SessionList, SessionOpen, Subscribe,
  TrackerFrame, Vec3, Error as WireError,
} from 'fusion-wire';

export const PROTOCOL = 'fusion.v1';

export interface Pose {
  session: string;
  sequence: number;
  joints: Float32Array;   // 65 x 3
  targets: Float32Array;  // n x 3
  correctUs: number;
  windowAgeUs: number;
  solveUs: number;
  steps: number;
  bodyHeightM: number;  // the body's height, given at SessionOpen or estimated; 0 unknown
  translation: Float32Array;  // 3: SMPL-X transl
  rotations: Float32Array;    // 55 x 3: local axis-angles in SMPL-X joint order
}

export interface SessionInfo {
  session: string;
  clientName: string;
  frames: number;
  bodyHeightM: number;
  heightEstimated: boolean;
}

export type Incoming =
  | { kind: 'pose'; pose: Pose }
  | { kind: 'sessions'; sessions: SessionInfo[] }
  | { kind: 'error'; code: number; text: string }
  // From the service; reconnect: the instance is draining, connect again (through the balancer).
  | { kind: 'close'; reason: string; reconnect: boolean }
  | { kind: 'other' }
  | { kind: 'bad'; reason: string };

function vec3s(n: number, get: (i: number, v: Vec3) => Vec3 | null): Float32Array {
  const out = new Float32Array(3 * n);
  const v = new Vec3();
  for (let i = 0; i < n; ++i) {
    const p = get(i, v);
    if (!p) continue;
    out[3 * i] = p.x(); out[3 * i + 1] = p.y(); out[3 * i + 2] = p.z();
  }
  return out;
}

// The 55 local rotations of a pose: global_orient, body (21), jaw, eyes, hands (15 + 15).
function rotations(p: PoseFrame): Float32Array {
  const out = new Float32Array(55 * 3);
  const put = (j: number, v: Vec3 | null) => {
    if (v) { out[3 * j] = v.x(); out[3 * j + 1] = v.y(); out[3 * j + 2] = v.z(); }
  };
  const v = new Vec3();
  put(0, p.globalOrient(v));
  for (let i = 0; i < Math.min(p.bodyPoseLength(), 21); ++i) put(1 + i, p.bodyPose(i, v));
  put(22, p.jawPose(v));
  put(23, p.leyePose(v));
  put(24, p.reyePose(v));
  for (let i = 0; i < Math.min(p.leftHandPoseLength(), 15); ++i) put(25 + i, p.leftHandPose(i, v));
  for (let i = 0; i < Math.min(p.rightHandPoseLength(), 15); ++i) put(40 + i, p.rightHandPose(i, v));
  return out;
}

export function decode(bytes: Uint8Array): Incoming {
  try {
    if (bytes.length < 8 || bytes.length > 1 << 20) return { kind: 'bad', reason: 'size' };
    const bb = new flatbuffers.ByteBuffer(bytes);
    if (!Envelope.bufferHasIdentifier(bb)) return { kind: 'bad', reason: 'identifier' };
    const env = Envelope.getRootAsEnvelope(bb);
    switch (env.messageType()) {
      case Message.PoseFrame: {
        const p = env.message(new PoseFrame()) as PoseFrame;
        const n = p.jointsLength();
        if (n !== 65) return { kind: 'bad', reason: `pose with ${n} joints` };
        const t = p.timings();
        return {
          kind: 'pose',
          pose: {
            session: p.session() ?? '',
            sequence: p.sequence(),
            joints: vec3s(n, (i, v) => p.joints(i, v)),
            targets: vec3s(Math.min(p.targetsLength(), 65), (i, v) => p.targets(i, v)),
            correctUs: t?.correctUs() ?? 0,
            windowAgeUs: t?.windowAgeUs() ?? 0,
            solveUs: t?.solveUs() ?? 0,
            steps: t?.steps() ?? 0,
            bodyHeightM: p.bodyHeightM(),
            translation: vec3s(1, (_, v) => p.translation(v)),
            rotations: rotations(p),
          },
        };
      }
      case Message.SessionList: {
        const l = env.message(new SessionList()) as SessionList;
        const sessions: SessionInfo[] = [];
        for (let i = 0; i < Math.min(l.sessionsLength(), 1024); ++i) {
          const s = l.sessions(i);
          if (s) {
            sessions.push({
              session: s.session() ?? '', clientName: s.clientName() ?? '', frames: Number(s.frames()),
              bodyHeightM: s.bodyHeightM(), heightEstimated: s.heightEstimated(),
            });
          }
        }
        return { kind: 'sessions', sessions };
      }
      case Message.Error: {
        const e = env.message(new WireError()) as WireError;
        return { kind: 'error', code: e.code(), text: e.text() ?? '' };
      }
      case Message.Close: {
        const c = env.message(new Close()) as Close;
        return { kind: 'close', reason: c.reason() ?? '', reconnect: c.reconnect() };
      }
      default:
        return { kind: 'other' };
    }
  } catch (e) {
    return { kind: 'bad', reason: String(e) };
  }
}

function finish(b: flatbuffers.Builder, type: Message, offset: flatbuffers.Offset): Uint8Array {
  Envelope.finishEnvelopeBuffer(b, Envelope.createEnvelope(b, type, offset));
  return b.asUint8Array();
}

export function encodeSubscribe(sessions: string[]): Uint8Array {
  const b = new flatbuffers.Builder(256);
  const ids = Subscribe.createSessionsVector(b, sessions.map((s) => b.createString(s)));
  return finish(b, Message.Subscribe, Subscribe.createSubscribe(b, ids));
}

// A session id of the client's own: it goes in the URL too, so a balancer can send every
// connection of the session to the instance holding its window.
export function newSessionId(): string {
  const bytes = crypto.getRandomValues(new Uint8Array(8));
  return 'c-' + Array.from(bytes, (x) => x.toString(16).padStart(2, '0')).join('');
}

export function withSession(url: string, session: string): string {
  return `${url}${url.includes('?') ? '&' : '?'}session=${encodeURIComponent(session)}`;
}

export function encodeSessionOpen(clientName: string, inputs: number, sessionId = ''): Uint8Array {
  const b = new flatbuffers.Builder(256);
  const name = b.createString(clientName), token = b.createString('');
  const session = b.createString(sessionId);
  return finish(b, Message.SessionOpen,
                SessionOpen.createSessionOpen(b, name, token, 0, inputs as Parts, session));
}

// A rigid pose: position xyz, orientation xyzw.
export type Rigid = [number, number, number, number, number, number, number];

export interface Tracker {
  timestampUs: bigint;
  sequence: number;
  valid: number;
  head?: Rigid;
  leftWrist?: Rigid;
  rightWrist?: Rigid;
  leftHand?: Rigid[];   // 26 OpenXR joints
  rightHand?: Rigid[];
}

export const PART = {
  Head: 1, LeftWrist: 2, RightWrist: 4, LeftFingertips: 8, RightFingertips: 16,
  LeftHandJoints: 32, RightHandJoints: 64,
};

export function encodeTrackerFrame(t: Tracker): Uint8Array {
  const b = new flatbuffers.Builder(4096);
  const hand = (joints: Rigid[] | undefined, start: (b: flatbuffers.Builder, n: number) => void) => {
    if (!joints) return 0;
    start(b, joints.length);
    for (let i = joints.length - 1; i >= 0; --i) Pose3.createPose3(b, ...joints[i]);
    return b.endVector();
  };
  const left = hand(t.leftHand, TrackerFrame.startLeftHandVector);
  const right = hand(t.rightHand, TrackerFrame.startRightHandVector);
  TrackerFrame.startTrackerFrame(b);
  TrackerFrame.addTimestampUs(b, t.timestampUs);
  TrackerFrame.addSequence(b, t.sequence);
  TrackerFrame.addValid(b, t.valid as Parts);
  if (t.head) TrackerFrame.addHead(b, Pose3.createPose3(b, ...t.head));
  if (t.leftWrist) TrackerFrame.addLeftWrist(b, Pose3.createPose3(b, ...t.leftWrist));
  if (t.rightWrist) TrackerFrame.addRightWrist(b, Pose3.createPose3(b, ...t.rightWrist));
  if (left) TrackerFrame.addLeftHand(b, left);
  if (right) TrackerFrame.addRightHand(b, right);
  return finish(b, Message.TrackerFrame, TrackerFrame.endTrackerFrame(b));
}

// A recorded stream (.fsnrec, protocol/record.h): "FSNREC1\n", then [u64 time][u32 size][bytes].
export function readRecording(data: ArrayBuffer): { timeUs: number; pose: Pose }[] {
  const bytes = new Uint8Array(data);
  const magic = new TextDecoder().decode(bytes.subarray(0, 8));
  if (magic !== 'FSNREC1\n') throw new Error('not a fusion recording (no FSNREC1 header)');
  const view = new DataView(data);
  const out: { timeUs: number; pose: Pose }[] = [];
  for (let at = 8; at + 12 <= bytes.length;) {
    const time = Number(view.getBigUint64(at, true));
    const size = view.getUint32(at + 8, true);
    at += 12;
    if (at + size > bytes.length) throw new Error(`truncated record at byte ${at - 12}`);
    const m = decode(bytes.slice(at, at + size));
    if (m.kind === 'pose') out.push({ timeUs: time, pose: m.pose });
    at += size;
  }
  return out;
}
