fusion_module(NAME data TORCH
  SOURCES amass.cc bvh.cc bvh_export.cc curation.cc dataset.cc default_body_derivation.cc
          from_motion.cc joint_map.cc motion_file.cc object_capture.cc prepare.cc retarget.cc
          sequence.cc sources.cc
  DEPS fusion::motion fusion::body fusion::core nlohmann_json::nlohmann_json
       ${FUSION_LIBARCHIVE_TARGET})
# Without libarchive (the device machine's build, FUSION_TRAINER_ONLY) sources read folders only.
if(FUSION_LIBARCHIVE_TARGET)
  target_compile_definitions(fusion_data PRIVATE FUSION_HAVE_LIBARCHIVE=1)
endif()
