// The user's own body (fusion-serve --smplx): the SMPL-X mesh the service serves once at /body,
// skinned in three.js by each pose's 55 local joint rotations and translation (linear blend
// skinning with the file's four strongest weights a vertex; the pose blend shapes are left out),
// with the tracker targets as markers. main.ts falls back to BodyView's capsules when the
// service has no mesh.
import * as THREE from 'three';
import { TargetMarkers } from './body';
import type { Pose } from './wire';

export interface MeshData {
  vertices: number[];     // V x 3, metres
  faces: number[];        // F x 3
  joints: number[];       // 55 x 3 rest joints
  parents: number[];      // 55, -1 for the pelvis
  skin_index: number[];   // V x 4
  skin_weight: number[];  // V x 4
  height_m: number;
}

// The service's mesh, or null when it has none (404) or cannot be reached.
export async function fetchMesh(url: string): Promise<MeshData | null> {
  try {
    const r = await fetch(url);
    if (!r.ok) return null;
    const m = (await r.json()) as MeshData;
    const v = m.vertices.length / 3;
    const ok = m.joints.length === 55 * 3 && m.parents.length === 55 &&
      m.skin_index.length === 4 * v && m.skin_weight.length === 4 * v && m.faces.length % 3 === 0 &&
      m.faces.every((f) => f >= 0 && f < v) && m.skin_index.every((j) => j >= 0 && j < 55);
    return ok ? m : null;
  } catch {
    return null;
  }
}

export class MeshView {
  readonly group = new THREE.Group();
  private readonly bones: THREE.Bone[] = [];
  private readonly rest: THREE.Vector3;
  private readonly markers: TargetMarkers;
  private readonly axis = new THREE.Vector3();

  constructor(private readonly data: MeshData, color: THREE.ColorRepresentation) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.Float32BufferAttribute(data.vertices, 3));
    geometry.setIndex(data.faces);
    geometry.setAttribute('skinIndex', new THREE.Uint16BufferAttribute(data.skin_index, 4));
    geometry.setAttribute('skinWeight', new THREE.Float32BufferAttribute(data.skin_weight, 4));
    geometry.computeVertexNormals();
    const at = (j: number) => new THREE.Vector3().fromArray(data.joints, 3 * j);
    for (let j = 0; j < 55; ++j) {
      const bone = new THREE.Bone();
      const p = data.parents[j];
      bone.position.copy(p < 0 ? at(j) : at(j).sub(at(p)));
      if (p >= 0) this.bones[p].add(bone);
      this.bones.push(bone);
    }
    this.rest = at(0);
    const material = new THREE.MeshStandardMaterial({
      color, roughness: 0.55, metalness: 0.05, side: THREE.DoubleSide,
    });
    const mesh = new THREE.SkinnedMesh(geometry, material);
    mesh.castShadow = true;
    mesh.frustumCulled = false;  // the bind-pose bounds do not follow the skinned body
    mesh.add(this.bones[0]);
    mesh.bind(new THREE.Skeleton(this.bones));
    this.group.add(mesh);
    this.markers = new TargetMarkers(this.group);
  }

  show(pose: Pose): void {
    // A session at another height than the file's body: the mesh scaled to it.
    const s = pose.bodyHeightM > 0 ? pose.bodyHeightM / this.data.height_m : 1;
    const skinned = this.group.children[0];
    skinned.scale.setScalar(s);
    for (let j = 0; j < 55; ++j) {
      const r = pose.rotations;
      this.axis.set(r[3 * j], r[3 * j + 1], r[3 * j + 2]);
      const angle = this.axis.length();
      if (angle < 1e-8) this.bones[j].quaternion.identity();
      else this.bones[j].quaternion.setFromAxisAngle(this.axis.divideScalar(angle), angle);
    }
    this.bones[0].position.set(this.rest.x + pose.translation[0] / s,
                               this.rest.y + pose.translation[1] / s,
                               this.rest.z + pose.translation[2] / s);
    this.markers.update(pose.targets);
  }

  dispose(): void {
    this.group.traverse((o) => {
      if (o instanceof THREE.Mesh) {
        o.geometry.dispose();
        (o.material as THREE.Material).dispose();
      }
    });
  }
}
