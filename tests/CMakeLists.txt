include(GoogleTest)
add_subdirectory(runtime)
