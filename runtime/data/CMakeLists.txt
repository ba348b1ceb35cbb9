fusion_module(NAME data TORCH
  SOURCES amass.cc bvh.cc bvh_export.cc curation.cc dataset.cc default_body_derivation.cc
          from_motion.cc joint_map.cc motion_file.cc object_capture.cc prepare.cc retarget.cc
          sequence.cc sources.cc
  DEPS fusion::motion fusion::body fusion::core nlohmann_json::nlohmann_json PkgConfig::LIBARCHIVE)
