# Runtime modules, in dependency order: each may use only the ones above it.
add_subdirectory(core)
add_subdirectory(body)
add_subdirectory(motion)
add_subdirectory(data)
add_subdirectory(diffusion)
if(NOT FUSION_TRAINER_ONLY)  # the device machine's build trains and nothing else
  add_subdirectory(dno)
  add_subdirectory(stream)
endif()
