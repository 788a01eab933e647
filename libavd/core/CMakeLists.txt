file(GLOB AVD_SCHEMAS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/schemas/*.schema.json)
set(AVD_SCHEMAS_CC ${CMAKE_CURRENT_BINARY_DIR}/embedded_schemas.cc)
string(REPLACE ";" "|" AVD_SCHEMAS_ARG "${AVD_SCHEMAS}")
add_custom_command(
  OUTPUT ${AVD_SCHEMAS_CC}
  COMMAND ${CMAKE_COMMAND} -DOUT=${AVD_SCHEMAS_CC} "-DSCHEMAS=${AVD_SCHEMAS_ARG}"
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_schemas.cmake
  VERBATIM
  DEPENDS ${AVD_SCHEMAS} ${PROJECT_SOURCE_DIR}/cmake/embed_schemas.cmake
  COMMENT "Embedding schemas/*.schema.json")

find_package(Git QUIET)
set(AVD_GIT_COMMIT "")
if(GIT_FOUND AND EXISTS ${PROJECT_SOURCE_DIR}/.git)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --short HEAD
                  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                  OUTPUT_VARIABLE AVD_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
endif()
configure_file(version.cc.in ${CMAKE_CURRENT_BINARY_DIR}/version.cc @ONLY)

avd_add_library(core
  SOURCES assignment.cc error.cc filters.cc hash.cc json.cc log.cc options.cc output.cc parallel.cc paths.cc progress.cc shards.cc
          stats.cc
          ${CMAKE_CURRENT_BINARY_DIR}/version.cc ${AVD_SCHEMAS_CC}
  PUBLIC_DEPS nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE_DEPS OpenSSL::Crypto)
target_include_directories(avd_core SYSTEM PRIVATE ${VALIJSON_INCLUDE_DIR})
