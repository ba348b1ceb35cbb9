# The viewer: npm packages from the committed lockfile (npm ci, only when the lockfile changes),
# the protocol's TypeScript from flatc, one esbuild bundle in build/web_viewer/dist, which
# fusion-serve serves.
find_program(NPM npm REQUIRED)
find_program(NODE node REQUIRED)
set(VIEWER_OUT ${PROJECT_BINARY_DIR}/web_viewer)
file(GLOB VIEWER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*)
add_custom_command(
  OUTPUT ${VIEWER_OUT}/npm.stamp
  COMMAND ${NPM} ci --no-audit --no-fund --loglevel=error
  COMMAND ${CMAKE_COMMAND} -E touch ${VIEWER_OUT}/npm.stamp
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/package.json ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json
  WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
  COMMENT "web_viewer: npm ci")
add_custom_command(
  OUTPUT ${VIEWER_OUT}/dist/viewer.js
  COMMAND ${NODE} build.mjs --out ${VIEWER_OUT} --flatc ${FLATC}
          --schema ${PROJECT_SOURCE_DIR}/protocol/fusion.fbs
  DEPENDS ${VIEWER_OUT}/npm.stamp ${VIEWER_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/build.mjs
          ${PROJECT_SOURCE_DIR}/protocol/fusion.fbs
  WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
  COMMENT "web_viewer: flatc --ts and esbuild")
add_custom_target(web_viewer ALL DEPENDS ${VIEWER_OUT}/dist/viewer.js)
