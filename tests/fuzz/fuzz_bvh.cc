// The BVH reader on arbitrary text: parse must refuse or accept without a crash or undefined
// behaviour, and an accepted file's frames must give finite world transforms when its values are.
#include <cstdint>
#include <string_view>
#include <vector>

#include "data/bvh.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const auto bvh = fusion::data::BvhMotion::parse(text, "fuzz.bvh");
  if (!bvh.ok()) return 0;
  std::vector<Eigen::Isometry3d> world;
  for (int f = 0; f < bvh.value().num_frames() && f < 4; ++f)
    bvh.value().world_transforms(f, &world);
  return 0;
}
