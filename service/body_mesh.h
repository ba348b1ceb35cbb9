// The answer body's mesh for the viewer: what it needs to draw the user's own SMPL-X body
// skinned by the streamed poses, served once at /body.
#pragma once

#include <string>

#include "body/body_model.h"

namespace fusion::service {

// JSON: "vertices" (V x 3, the shaped rest mesh, metres), "faces" (F x 3 vertex ids), "joints"
// (55 x 3 rest joints), "parents" (55; -1 for the pelvis), "skin_index" and "skin_weight" (V x 4:
// each vertex's four strongest joints, weights renormalised), "height_m". Empty when the body
// has no SMPL-X model (the viewer then draws capsules).
std::string body_mesh_json(const body::BodyModel& body);

}  // namespace fusion::service
