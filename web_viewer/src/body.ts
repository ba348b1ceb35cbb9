// One streamed body in the scene: a capsule per bone of the default skeleton (all 30 finger
// joints included), the tracker targets it was given as markers, and a trail of past frames
// drawn lighter to darker.
import * as THREE from 'three';
import { NUM_KEYPOINTS, PARENTS, boneRadius } from './skeleton';
import type { Pose } from './wire';

const UP = new THREE.Vector3(0, 1, 0);
const TRAIL = 8;               // past frames kept
const TRAIL_EVERY_MS = 250;

// The tracker targets a pose was given (head and wrists, then the fingertips) as markers.
export class TargetMarkers {
  private readonly markers: THREE.Mesh[] = [];

  constructor(group: THREE.Group) {
    const material = new THREE.MeshBasicMaterial({ color: 0xff3355 });
    for (let i = 0; i < 13; ++i) {
      const m = new THREE.Mesh(new THREE.SphereGeometry(i < 3 ? 0.025 : 0.008, 10, 8), material);
      m.visible = false;
      this.markers.push(m);
      group.add(m);
    }
  }

  update(targets: Float32Array): void {
    for (let i = 0; i < this.markers.length; ++i) {
      const visible = 3 * i + 2 < targets.length;
      this.markers[i].visible = visible;
      if (visible) this.markers[i].position.fromArray(targets, 3 * i);
    }
  }
}

export class BodyView {
  readonly group = new THREE.Group();
  private bones: { mesh: THREE.Mesh; child: number; parent: number }[] = [];
  private readonly markers: TargetMarkers;
  private trail: THREE.LineSegments[] = [];
  private lastTrailMs = 0;
  private readonly a = new THREE.Vector3();
  private readonly b = new THREE.Vector3();

  constructor(color: THREE.ColorRepresentation) {
    const material = new THREE.MeshStandardMaterial({ color, roughness: 0.6, metalness: 0.05 });
    for (let k = 1; k < NUM_KEYPOINTS; ++k) {
      const r = boneRadius(k);
      if (r === 0) continue;
      // A unit-length capsule along +Y, scaled to the bone each frame.
      const mesh = new THREE.Mesh(new THREE.CapsuleGeometry(r, 1, 4, 8), material);
      mesh.castShadow = true;
      this.group.add(mesh);
      this.bones.push({ mesh, child: k, parent: PARENTS[k] });
    }
    const head = new THREE.Mesh(new THREE.SphereGeometry(0.1, 16, 12), material);
    head.castShadow = true;
    this.group.add(head);
    this.bones.push({ mesh: head, child: 15, parent: -1 });
    this.markers = new TargetMarkers(this.group);
  }

  show(pose: Pose, nowMs: number): void { this.update(pose.joints, pose.targets, nowMs); }

  update(joints: Float32Array, targets: Float32Array, nowMs: number): void {
    for (const { mesh, child, parent } of this.bones) {
      this.a.fromArray(joints, 3 * child);
      if (parent < 0) {  // the head sphere, a little above the head joint
        mesh.position.set(this.a.x, this.a.y + 0.08, this.a.z);
        continue;
      }
      this.b.fromArray(joints, 3 * parent);
      const length = this.a.distanceTo(this.b);
      mesh.visible = length > 1e-4;
      if (!mesh.visible) continue;
      mesh.position.addVectors(this.a, this.b).multiplyScalar(0.5);
      mesh.quaternion.setFromUnitVectors(UP, this.a.sub(this.b).normalize());
      mesh.scale.set(1, length, 1);
    }
    this.markers.update(targets);
    if (nowMs - this.lastTrailMs > TRAIL_EVERY_MS) {
      this.lastTrailMs = nowMs;
      this.pushTrail(joints);
    }
  }

  private pushTrail(joints: Float32Array): void {
    const positions: number[] = [];
    for (let k = 1; k < NUM_KEYPOINTS; ++k) {
      if (boneRadius(k) === 0) continue;
      positions.push(joints[3 * PARENTS[k]], joints[3 * PARENTS[k] + 1], joints[3 * PARENTS[k] + 2],
                     joints[3 * k], joints[3 * k + 1], joints[3 * k + 2]);
    }
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.Float32BufferAttribute(positions, 3));
    const line = new THREE.LineSegments(
        geometry, new THREE.LineBasicMaterial({ color: 0x9aa7b8, transparent: true }));
    this.trail.push(line);
    this.group.add(line);
    if (this.trail.length > TRAIL) {
      const old = this.trail.shift()!;
      this.group.remove(old);
      old.geometry.dispose();
      (old.material as THREE.Material).dispose();
    }
    // Older frames lighter, newer darker (the paper's figures' style).
    this.trail.forEach((l, i) => {
      const m = l.material as THREE.LineBasicMaterial;
      m.opacity = 0.15 + 0.6 * (i / TRAIL);
    });
  }

  dispose(): void {
    this.group.traverse((o) => {
      if (o instanceof THREE.Mesh || o instanceof THREE.LineSegments) o.geometry.dispose();
    });
  }
}
