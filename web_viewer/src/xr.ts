// WebXR client mode: in a headset browser with hand tracking, "Enter VR" opens an immersive
// session; every XR frame sends the viewer pose and both hands' joints (WebXR's 25, as the 26
// OpenXR joints the protocol carries) as a tracker frame on a WebSocket of its own, and the
// body that comes back is drawn around the user.
import * as THREE from 'three';
import {
  decode, encodeSessionOpen, encodeTrackerFrame, newSessionId, PART, Pose, PROTOCOL, Rigid, withSession,
} from './wire';

export interface XrClient { onFrame(frame: XRFrame): void }

export function setUpXr(renderer: THREE.WebGLRenderer, button: HTMLElement, statusEl: HTMLElement,
                        url: () => string, onPose: (p: Pose) => void): XrClient {
  let socket: WebSocket | null = null, space: XRReferenceSpace | null = null;
  let sent = 0, received = 0, sequence = 0;
  const matrices = new Float32Array(16 * 25);
  const show = () => {
    statusEl.dataset.sent = String(sent);
    statusEl.dataset.received = String(received);
    statusEl.textContent = socket ? `VR client: ${sent} frames sent, ${received} poses back` : '';
  };

  const xr = (navigator as Navigator & { xr?: XRSystem }).xr;
  xr?.isSessionSupported('immersive-vr').then((ok) => { button.hidden = !ok; }).catch(() => {});

  button.addEventListener('click', async () => {
    if (!xr) return;
    const session = await xr.requestSession('immersive-vr', {
      requiredFeatures: ['local-floor'], optionalFeatures: ['hand-tracking'],
    });
    await renderer.xr.setSession(session);
    space = await session.requestReferenceSpace('local-floor');
    // One session id for the whole XR session, in the URL for a balancer; a connection that
    // drops (or a draining instance's Close{reconnect}) connects again and reopens it.
    const id = newSessionId();
    let live = true;
    const open = () => {
      const ws = new WebSocket(withSession(url(), id), PROTOCOL);
      ws.binaryType = 'arraybuffer';
      let opened = false;
      ws.onopen = () => {
        opened = true;
        ws.send(encodeSessionOpen('webxr',
            PART.Head | PART.LeftWrist | PART.RightWrist | PART.LeftHandJoints | PART.RightHandJoints,
            id));
      };
      ws.onmessage = (e) => {
        const m = decode(new Uint8Array(e.data as ArrayBuffer));
        if (m.kind === 'pose') { received++; onPose(m.pose); }
        else if (m.kind === 'close' && m.reconnect) ws.close();
      };
      ws.onclose = () => {
        if (socket === ws) socket = null;
        if (live) setTimeout(open, opened ? 0 : 500);  // at once after a drop, slower when refused
      };
      socket = ws;
    };
    open();
    session.addEventListener('end', () => { live = false; socket?.close(); socket = null; show(); });
  });

  const rigid = (t: XRRigidTransform): Rigid =>
    [t.position.x, t.position.y, t.position.z, t.orientation.x, t.orientation.y, t.orientation.z,
     t.orientation.w];
  // WebXR's joints are OpenXR's without the palm: the palm sits at the middle metacarpal.
  const openxrHand = (m: Float32Array): Rigid[] => {
    const at = (j: number): Rigid => {
      const mat = new THREE.Matrix4().fromArray(m, 16 * j);
      const p = new THREE.Vector3(), q = new THREE.Quaternion(), s = new THREE.Vector3();
      mat.decompose(p, q, s);
      return [p.x, p.y, p.z, q.x, q.y, q.z, q.w];
    };
    const joints: Rigid[] = [at(10)];
    for (let j = 0; j < 25; ++j) joints.push(at(j));
    return joints;
  };

  return {
    onFrame(frame: XRFrame) {
      if (!socket || socket.readyState !== WebSocket.OPEN || !space) return;
      const viewer = frame.getViewerPose(space);
      if (!viewer) return;
      let valid = PART.Head;
      const t: Parameters<typeof encodeTrackerFrame>[0] = {
        timestampUs: BigInt(Math.round(performance.now() * 1000)), sequence: sequence++, valid,
        head: rigid(viewer.transform),
      };
      for (const source of frame.session.inputSources) {
        const hand = source.hand;
        if (!hand || (source.handedness !== 'left' && source.handedness !== 'right')) continue;
        const fill = (frame as XRFrame & { fillPoses?: (s: Iterable<XRSpace>, b: XRSpace, m: Float32Array) => boolean }).fillPoses;
        if (!fill || !fill.call(frame, hand.values(), space, matrices)) continue;
        const joints = openxrHand(matrices);
        if (source.handedness === 'left') {
          t.leftHand = joints; t.leftWrist = joints[1]; valid |= PART.LeftHandJoints | PART.LeftWrist;
        } else {
          t.rightHand = joints; t.rightWrist = joints[1]; valid |= PART.RightHandJoints | PART.RightWrist;
        }
      }
      t.valid = valid;
      socket.send(encodeTrackerFrame(t));
      sent++;
      show();
    },
  };
}
