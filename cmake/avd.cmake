# Helpers shared by every target of the suite.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# Compiler warnings for our own code (never for third-party headers, which are SYSTEM).
function(avd_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
                                           -Wold-style-cast -Wcast-align -Woverloaded-virtual
                                           -Wformat=2 -Wimplicit-fallthrough)
  if(AVD_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# avd_add_library(<module> SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
# One folder libavd/<module>/ is one target avd_<module> (design §2). Headers are included as
# "libavd/<module>/x.h"; a module links only the modules below it, so a wrong layering fails to
# link and is also caught by the layers test (scripts/check-layers.py).
function(avd_add_library module)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  set(target avd_${module})
  add_library(${target} STATIC ${ARG_SOURCES})
  add_library(avd::${module} ALIAS ${target})
  target_include_directories(${target} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                              $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${target} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME ${module})
  install(TARGETS ${target} EXPORT avdTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/libavd/${module}
          FILES_MATCHING PATTERN "*.h")
  avd_warnings(${target})
endfunction()

# avd_add_tool(avd-<name> SOURCES ... DEPS ...): a thin executable (CLI11 -> options -> library).
function(avd_add_tool name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  avd_warnings(${name})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  install(TARGETS ${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

# Sanitizers for the whole tree, set before any target exists so that every library, tool and
# test is instrumented alike (mixing instrumented and plain code hides container overflows).
if(AVD_SANITIZE AND AVD_FUZZ)
  message(FATAL_ERROR "AVD_SANITIZE and AVD_FUZZ are separate builds; pick one")
endif()
# Sanitizer and fuzz builds are for finding bugs, not for speed: -O1 with line tables only (-g1,
# enough for the file:line of every frame in a report) halves GCC's compile time against
# RelWithDebInfo's -O2 -g (cli/parse.cc under ASan+UBSan: 30 s -> 15 s; core/json.cc: 67 s ->
# 35 s), which is most of the CI's sanitizer stage. Given after the build type's flags, so they win.
set(AVD_CHECK_BUILD_FLAGS -O1 -g1)
if(AVD_SANITIZE)
  # -fno-sanitize-recover: undefined behaviour aborts the test instead of printing and passing.
  # Two UBSan checks stay off: vptr (dynamic type of every polymorphic access) and object-size
  # (bounds ASan checks anyway) nearly double GCC's compile time on the Eigen/nlohmann-heavy
  # files (dataset/build.cc: 135 s with them, 67 s without, 29 s unsanitized), which the CI's
  # 2 cores cannot afford.
  set(AVD_SANITIZERS "${AVD_SANITIZE}")
  if(AVD_SANITIZERS MATCHES "^(ON|on|On|TRUE|true|1|YES|yes)$")
    set(AVD_SANITIZERS address,undefined)
  endif()
  if(NOT AVD_SANITIZERS MATCHES "^[a-z,-]+$")
    message(FATAL_ERROR "AVD_SANITIZE=${AVD_SANITIZE}: give sanitizer names, e.g. address,undefined")
  endif()
  set(AVD_SANITIZE_FLAGS -fsanitize=${AVD_SANITIZERS})
  if(AVD_SANITIZERS MATCHES "undefined")
    list(APPEND AVD_SANITIZE_FLAGS -fno-sanitize=vptr,object-size -fno-sanitize-recover=undefined)
  endif()
  add_compile_options(${AVD_SANITIZE_FLAGS} -fno-omit-frame-pointer ${AVD_CHECK_BUILD_FLAGS})
  add_link_options(${AVD_SANITIZE_FLAGS})
endif()
if(AVD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "AVD_FUZZ needs clang (libFuzzer): CXX=clang++-14 CC=clang-14")
  endif()
  # Library code gets the coverage hooks but not libFuzzer's main(); the fuzz targets link
  # -fsanitize=fuzzer themselves (tests/fuzz/CMakeLists.txt).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer ${AVD_CHECK_BUILD_FLAGS})
  add_link_options(-fsanitize=address,undefined)
endif()

# GCC 12 with -fsanitize=address warns -Wmaybe-uninitialized inside <regex> (the std::function
# of a moved regex_automaton.h _State), a false positive that -Werror turns into a failed build.
# Only the two files that compile a std::regex hit it (json.cc through valijson's "pattern"
# support, ffmpeg_util.cc itself); they lose that one warning, in the sanitizer build only.
# Called after add_subdirectory(libavd), since source properties live in the file's directory.
function(avd_sanitizer_source_quirks)
  if(NOT AVD_SANITIZE OR NOT CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    return()
  endif()
  foreach(file IN ITEMS core/json.cc media/ffmpeg_util.cc)
    get_filename_component(dir ${PROJECT_SOURCE_DIR}/libavd/${file} DIRECTORY)
    set_source_files_properties(${PROJECT_SOURCE_DIR}/libavd/${file} DIRECTORY ${dir}
                                PROPERTIES COMPILE_OPTIONS -Wno-maybe-uninitialized)
  endforeach()
endfunction()

# `cmake --install build --prefix P` puts the tools in P/bin, the avd_* libraries and headers in
# P/lib and P/include/libavd, and a package config, so that another project can
#   find_package(avd CONFIG REQUIRED)  target_link_libraries(app PRIVATE avd::eval)
# (tests/install/ checks it). The config finds the same Debian packages this build used.
function(avd_install_package)
  set(dir ${CMAKE_INSTALL_LIBDIR}/cmake/avd)
  install(EXPORT avdTargets NAMESPACE avd:: DESTINATION ${dir})
  configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/avdConfig.cmake.in
                                ${PROJECT_BINARY_DIR}/avdConfig.cmake INSTALL_DESTINATION ${dir})
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/avdConfigVersion.cmake
                                   COMPATIBILITY SameMinorVersion)
  install(FILES ${PROJECT_BINARY_DIR}/avdConfig.cmake ${PROJECT_BINARY_DIR}/avdConfigVersion.cmake
          DESTINATION ${dir})
endfunction()
