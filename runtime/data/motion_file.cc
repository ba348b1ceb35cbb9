#include "data/motion_file.h"

#include <filesystem>

#include "core/strings.h"
#include "data/amass.h"
#include "data/bvh.h"
#include "data/joint_map.h"

namespace fusion::data {
namespace {

std::string lower_extension(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

Result<Sequence> retargeted(const BvhMotion& bvh, const std::string& name,
                            std::shared_ptr<const body::BodyModel> body,
                            const MotionFileOptions& options) {
  FUSION_ASSIGN_OR_RETURN(const JointMap map, options.joint_map.empty()
                                                  ? guess_joint_map(bvh, name)
                                                  : load_joint_map(options.joint_map, bvh, name));
  RetargetParams params;
  params.fps = options.fps;
  params.up = options.up;
  FUSION_ASSIGN_OR_RETURN(const Retargeter r,
                          Retargeter::body(bvh, map, std::move(body), params, name));
  return r.sequence(std::filesystem::path(name).stem().string(), name);
}

}  // namespace

Result<Sequence> load_motion(const std::string& path, std::shared_ptr<const body::BodyModel> body,
                             const MotionFileOptions& options) {
  const std::string ext = lower_extension(path);
  if (ext == ".npz") {
    AmassOptions amass;
    amass.fps = options.fps;
    return read_amass(path, amass);
  }
  if (ext != ".bvh")
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("'", path, "': expected a .bvh or .npz file"));
  FUSION_ASSIGN_OR_RETURN(const BvhMotion bvh, BvhMotion::read(path));
  return retargeted(bvh, path, std::move(body), options);
}

Result<Sequence> parse_bvh_motion(std::string_view text, const std::string& name,
                                  std::shared_ptr<const body::BodyModel> body,
                                  const MotionFileOptions& options) {
  FUSION_ASSIGN_OR_RETURN(const BvhMotion bvh, BvhMotion::parse(text, name));
  return retargeted(bvh, name, std::move(body), options);
}

}  // namespace fusion::data
