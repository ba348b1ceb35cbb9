// Writes a small SMPL-X model file in the real format (array names, shapes and dtypes as in
// SMPLX_NEUTRAL.npz) for tests. Vertex i < 55 sits on joint i and is skinned to it alone, with no
// pose blend shape, so it must follow that joint exactly; the others are random.
#pragma once

#include <string>

#include "core/npz.h"

namespace fusion::testing {

struct TestSmplxSpec {
  int extra_vertices = 40;
  int shape_dirs = 20;
  unsigned seed = 1;
};

// The archive; write it with NpzArchive::write.
NpzArchive make_test_smplx(const TestSmplxSpec& spec = {});

}  // namespace fusion::testing
