find_package(GTest 1.12 REQUIRED)
include(GoogleTest)

add_library(avd_test_support STATIC support/test_support.cc)
target_include_directories(avd_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(avd_test_support PUBLIC opencv_core GTest::gtest)
target_compile_definitions(avd_test_support PUBLIC
  AVD_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  AVD_BIN_DIR="${PROJECT_BINARY_DIR}/bin"
  AVD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
avd_warnings(avd_test_support)

# avd_add_test(<name> SOURCES ... DEPS ...): one gtest binary, its cases registered with CTest.
function(avd_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} avd_test_support GTest::gtest_main)
  avd_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
endfunction()

avd_add_test(core_tests SOURCES core/error_test.cc core/json_test.cc core/paths_test.cc core/progress_test.cc
             DEPS avd_core)
avd_add_test(media_tests SOURCES media/roundtrip_test.cc media/reader_test.cc media/probe_test.cc
             media/sound_file_test.cc
             DEPS avd_media)
avd_add_test(cli_tests SOURCES cli/probe_cli_test.cc cli/synth_cli_test.cc DEPS avd_cli)
add_dependencies(cli_tests avd-probe avd-synth)
add_dependencies(media_tests avd-probe)

# The layer rule of design §2, checked on the sources: a module includes only lower modules.
add_test(NAME layers COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/check-layers.py
                             ${PROJECT_SOURCE_DIR})
avd_add_test(synth_tests SOURCES synth/synth_test.cc DEPS avd_synth opencv_imgproc)
avd_add_test(lidar_tests SOURCES lidar/lvx_test.cc DEPS avd_lidar)
avd_add_test(stereo_tests SOURCES stereo/depth_map_test.cc DEPS avd_stereo)
