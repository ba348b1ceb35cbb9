# The wire protocol: fusion.fbs compiled by the installed flatc at build time (the generated
# header asserts flatc's exact version, so it is never committed), and the codec around it.
find_program(FLATC flatc REQUIRED)
set(FLATC ${FLATC} CACHE FILEPATH "flatc" FORCE)
set(FUSION_WIRE_HEADER ${CMAKE_CURRENT_BINARY_DIR}/fusion_generated.h)
add_custom_command(
  OUTPUT ${FUSION_WIRE_HEADER}
  COMMAND ${FLATC} --cpp --scoped-enums -o ${CMAKE_CURRENT_BINARY_DIR}
          ${CMAKE_CURRENT_SOURCE_DIR}/fusion.fbs
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fusion.fbs
  COMMENT "flatc: protocol/fusion.fbs")
add_custom_target(fusion_wire_header DEPENDS ${FUSION_WIRE_HEADER})

add_library(fusion_protocol STATIC codec.cc record.cc ${FUSION_WIRE_HEADER})
add_library(fusion::protocol ALIAS fusion_protocol)
target_include_directories(fusion_protocol PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(fusion_protocol PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(fusion_protocol PUBLIC fusion::base Eigen3::Eigen flatbuffers::flatbuffers)
fusion_warnings(fusion_protocol)
