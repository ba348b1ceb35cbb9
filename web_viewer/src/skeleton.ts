// The SMPL-X keypoints the service sends (55 joints, then 10 fingertips) and their parents,
// as in runtime/body/skeleton.h.
export const NUM_KEYPOINTS = 65;

export const PARENTS: readonly number[] = [
  -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15, 20, 25,
  26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38, 21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49,
  50, 21, 52, 53, 39, 27, 30, 36, 33, 54, 42, 45, 51, 48,
];

const JAW = 22, LEFT_EYE = 23, RIGHT_EYE = 24, FIRST_FINGER = 25;

// Capsule radius (metres) of the bone from a keypoint's parent to it; 0: no capsule.
export function boneRadius(k: number): number {
  if (k === 0 || k === JAW || k === LEFT_EYE || k === RIGHT_EYE) return 0;
  if (k >= FIRST_FINGER) return 0.009;                      // fingers and tips
  if (k === 3 || k === 6 || k === 9) return 0.085;          // spine
  if (k === 12 || k === 15) return 0.05;                    // neck, head
  if (k === 13 || k === 14) return 0.045;                   // collars
  if (k === 1 || k === 2) return 0.08;                      // hips
  if (k === 4 || k === 5) return 0.06;                      // thighs
  if (k === 7 || k === 8) return 0.045;                     // shins
  if (k === 10 || k === 11) return 0.035;                   // feet
  if (k === 16 || k === 17) return 0.045;                   // collar to shoulder
  if (k === 18 || k === 19) return 0.042;                   // upper arms
  return 0.033;                                             // forearms
}

export const HEAD = 15;
