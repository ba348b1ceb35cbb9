# Runtime modules, in dependency order: each may use only the ones above it.
add_subdirectory(core)
add_subdirectory(body)
add_subdirectory(motion)
add_subdirectory(data)
add_subdirectory(diffusion)
add_subdirectory(dno)
add_subdirectory(stream)
