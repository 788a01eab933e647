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

# The test programs' own code (case bodies, fixtures; the work they time is the libraries') is
# built -O1 with line tables in every build: GCC spends most of a test file's time generating
# gtest and nlohmann-json code, and -O1 -g1 takes 39 % of it off (dataset/build_test.cc: 26.4 s
# -> 16.1 s of CPU at -O2 -g), a quarter of the CI's plain build. Given after the build type's
# flags, so they win; the libraries keep the build type's optimisation.
set(AVD_TEST_CODE_FLAGS ${AVD_CHECK_BUILD_FLAGS})
target_compile_options(avd_test_support PRIVATE ${AVD_TEST_CODE_FLAGS})

# Time limits in seconds. Sanitized code runs 2-5x slower (more on a loaded 2-core machine):
# the sanitizer build gives every test four times as long rather than a looser limit for all.
if(AVD_SANITIZE)
  set(AVD_TEST_TIMEOUT 480)
else()
  set(AVD_TEST_TIMEOUT 120)
endif()

# avd_add_test(<name> SOURCES ... DEPS ... [PROPERTIES ...]): one gtest binary, its cases
# registered with CTest.
function(avd_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PROPERTIES" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} avd_test_support GTest::gtest_main)
  avd_warnings(${name})
  target_compile_options(${name} PRIVATE ${AVD_TEST_CODE_FLAGS})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${AVD_TEST_TIMEOUT} ${ARG_PROPERTIES})
endfunction()

# A synthetic session shared by the dataset tests, made once per test run by the real avd-synth.
set(AVD_FIXTURES ${CMAKE_CURRENT_BINARY_DIR}/fixtures)
set(AVD_FIXTURE_SESSION ${AVD_FIXTURES}/session20)
add_test(NAME fixture_session20
         COMMAND avd-synth --out ${AVD_FIXTURE_SESSION} --clips 20 --seed 5 --size 320x180 --duration-s 1
                 --config ${CMAKE_CURRENT_SOURCE_DIR}/data/synth-fixture.json --force)
set_tests_properties(fixture_session20 PROPERTIES FIXTURES_SETUP session20 TIMEOUT ${AVD_TEST_TIMEOUT})
# ... and a dataset built from it by the real avd-build.
set(AVD_FIXTURE_DATASET ${AVD_FIXTURES}/dataset20)
add_test(NAME fixture_dataset20
         COMMAND avd-build -q --session ${AVD_FIXTURE_SESSION} --out ${AVD_FIXTURE_DATASET} --no-cache)
set_tests_properties(fixture_dataset20 PROPERTIES FIXTURES_SETUP dataset20 FIXTURES_REQUIRED session20 TIMEOUT ${AVD_TEST_TIMEOUT})
# --no-cache still refreshes the cache, and the session is new each run: drop its entries after.
add_test(NAME fixture_dataset20_cleanup COMMAND ${CMAKE_COMMAND} -E rm -rf ${AVD_FIXTURE_DATASET}.cache)
set_tests_properties(fixture_dataset20_cleanup PROPERTIES FIXTURES_CLEANUP dataset20)
# A two-clip session and its dataset, for the bad-input corpus (tests/data/bad/cases.json): each of
# its rows copies what it breaks, so they must be small.
add_test(NAME fixture_session2
         COMMAND avd-synth -q --out ${AVD_FIXTURES}/session2 --clips 2 --seed 7 --size 192x108 --duration-s 0.5
                 --config ${CMAKE_CURRENT_SOURCE_DIR}/data/synth-fixture.json --force)
set_tests_properties(fixture_session2 PROPERTIES FIXTURES_SETUP session2 TIMEOUT 120)
add_test(NAME fixture_dataset2
         COMMAND avd-build -q --session ${AVD_FIXTURES}/session2 --out ${AVD_FIXTURES}/dataset2 --no-cache)
# The kill rows also break the 20-clip fixtures: dataset2 waits for them, so its users have all four.
set_tests_properties(fixture_dataset2 PROPERTIES FIXTURES_SETUP dataset2 FIXTURES_REQUIRED "session2;dataset20" TIMEOUT 120)
add_test(NAME fixture_dataset2_cleanup COMMAND ${CMAKE_COMMAND} -E rm -rf ${AVD_FIXTURES}/dataset2.cache)
set_tests_properties(fixture_dataset2_cleanup PROPERTIES FIXTURES_CLEANUP dataset2)
# The Slurm scale-out (issue 15): a real single-node Slurm started from nothing, the 20-clip
# session built and augmented in 4 shards + merge, byte-identical to local runs, and a killed
# shard resubmitted alone. Installs slurm-wlm + munge (scripts/install-deps.sh --slurm), so it
# runs only when asked: ctest -L slurm (.ci/run); scripts/test.sh leaves it out.
add_test(NAME slurm
         COMMAND ${PROJECT_SOURCE_DIR}/tests/slurm/run.sh $<TARGET_FILE_DIR:avd-build> ${AVD_FIXTURE_SESSION}
                 ${CMAKE_CURRENT_BINARY_DIR}/slurm)
set_tests_properties(slurm PROPERTIES LABELS slurm FIXTURES_REQUIRED session20 RUN_SERIAL TRUE TIMEOUT 900)
# The report page in headless Chromium (issue 16): no console message, every section, figure and
# strip there; the screenshot stays at build/artifacts/report-page.png (CI keeps it).
add_test(NAME report_browser
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/report/browser_test.py
                 $<TARGET_FILE:avd-eval> ${AVD_FIXTURE_DATASET} ${CMAKE_CURRENT_BINARY_DIR}/report-browser
                 ${CMAKE_BINARY_DIR}/artifacts/report-page.png)
set_tests_properties(report_browser PROPERTIES LABELS browser FIXTURES_REQUIRED dataset20 TIMEOUT 300)
avd_add_test(bad_input_tests SOURCES cli/bad_inputs_test.cc DEPS avd_dataset
             PROPERTIES FIXTURES_REQUIRED dataset2 ENVIRONMENT AVD_FIXTURES=${AVD_FIXTURES} TIMEOUT 180)
add_dependencies(bad_input_tests avd-probe avd-synth avd-build avd-augment avd-eval)
# A row added to the corpus is a new CTest: rebuilding the binary re-runs the test discovery.
set_property(SOURCE cli/bad_inputs_test.cc APPEND PROPERTY OBJECT_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/data/bad/cases.json)

avd_add_test(cli_tests SOURCES cli/parse_test.cc cli/probe_cli_test.cc cli/synth_cli_test.cc cli/build_cli_test.cc cli/eval_cli_test.cc
             cli/augment_cli_test.cc cli/report_page_test.cc
             DEPS avd_cli opencv_imgcodecs
             # dataset2 (the corpus's two-clip dataset) needs dataset20 too: both are made first.
             PROPERTIES FIXTURES_REQUIRED dataset2 ENVIRONMENT AVD_FIXTURES=${AVD_FIXTURES})
add_dependencies(cli_tests avd-probe avd-synth avd-build avd-eval avd-augment)

avd_add_test(core_tests SOURCES core/air_test.cc core/assignment_test.cc core/error_test.cc core/json_test.cc core/options_test.cc core/paths_test.cc core/progress_test.cc core/parallel_test.cc core/rle_test.cc core/shards_test.cc core/stats_test.cc
             DEPS avd_core)
avd_add_test(media_tests SOURCES media/roundtrip_test.cc media/reader_test.cc media/probe_test.cc
             media/sound_file_test.cc
             DEPS avd_media)
add_dependencies(media_tests avd-probe)

# docs/robustness.md shows the corpus's rows, rendered by this script: the two must agree.
add_test(NAME robustness_doc COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/robustness-table.py --check)

# The layer rule of design §2, checked on the sources: a module includes only lower modules.
add_test(NAME layers COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/check-layers.py
                             ${PROJECT_SOURCE_DIR})
# Two clean 4-clip sessions (AAC and float audio: the impact alone) for synth_tests' SynthSession
# cases, made once per test run by the real avd-synth (each case is its own process).
foreach(codec aac float)
  add_test(NAME fixture_synth_clean_${codec}
           COMMAND avd-synth -q --out ${AVD_FIXTURES}/synth-clean-${codec} --clips 4 --seed 7 --size 320x180
                   --duration-s 1.2 --audio ${codec} --config ${CMAKE_CURRENT_SOURCE_DIR}/data/synth-clean.json --force)
  set_tests_properties(fixture_synth_clean_${codec} PROPERTIES FIXTURES_SETUP synthclean TIMEOUT 120)
endforeach()
avd_add_test(synth_tests SOURCES synth/physics_test.cc synth/audio_test.cc synth/impact_bank_test.cc synth/render_test.cc
                          synth/sensors_test.cc synth/session_test.cc synth/long_test.cc
             DEPS avd_synth opencv_imgproc
             PROPERTIES FIXTURES_REQUIRED synthclean ENVIRONMENT AVD_FIXTURES=${AVD_FIXTURES})
add_dependencies(synth_tests avd-synth)
avd_add_test(lidar_tests SOURCES lidar/lvx_test.cc DEPS avd_lidar)
avd_add_test(stereo_tests SOURCES stereo/depth_map_test.cc DEPS avd_stereo)
avd_add_test(dataset_tests SOURCES dataset/build_test.cc dataset/delta_test.cc dataset/event_record_test.cc dataset/takes_test.cc DEPS avd_dataset avd_synth
             PROPERTIES FIXTURES_REQUIRED session20 ENVIRONMENT AVD_FIXTURES=${AVD_FIXTURES})
add_dependencies(dataset_tests avd-synth)
avd_add_test(pipeline_tests SOURCES pipeline/depth_test.cc pipeline/foreground_test.cc pipeline/sequence_test.cc pipeline/onset_test.cc
                             pipeline/contact_test.cc pipeline/frame_level_test.cc pipeline/pipeline_test.cc pipeline/segment_test.cc
                             pipeline/stream_test.cc DEPS avd_pipeline avd_synth)
avd_add_test(eval_tests SOURCES eval/clip_calibration_test.cc eval/drift_test.cc eval/metrics_test.cc eval/predictions_test.cc eval/score_test.cc
             DEPS avd_eval)

add_subdirectory(fuzz)

# Another project finds the installed suite with find_package(avd) (cmake/avdConfig.cmake.in).
# Not in the sanitizer build: its static libraries need the sanitizer runtimes to link.
if(NOT AVD_SANITIZE)
  add_test(NAME install_find_package
           COMMAND ${CMAKE_COMMAND} -DBUILD=${PROJECT_BINARY_DIR} -DSRC=${CMAKE_CURRENT_SOURCE_DIR}/install
                   -DWORK=${CMAKE_CURRENT_BINARY_DIR}/install-check -P ${CMAKE_CURRENT_SOURCE_DIR}/install/check.cmake)
  set_tests_properties(install_find_package PROPERTIES TIMEOUT ${AVD_TEST_TIMEOUT})
endif()
# avd-augment's delta and full runs of dataset20, made once per run for augment_tests.
foreach(store delta full)
  add_test(NAME fixture_augment20_${store}
           COMMAND avd-augment -q --dataset ${AVD_FIXTURE_DATASET} --out ${AVD_FIXTURES}/augment20-${store}
                   --count 8 --seed 3 --jobs 2 --store ${store})
  set_tests_properties(fixture_augment20_${store} PROPERTIES FIXTURES_SETUP augment20
                       FIXTURES_REQUIRED dataset20 TIMEOUT ${AVD_TEST_TIMEOUT})
endforeach()
avd_add_test(augment_tests SOURCES augment/paste_test.cc augment/augment_test.cc augment/pairs_test.cc
             DEPS avd_augment opencv_imgproc
             PROPERTIES FIXTURES_REQUIRED augment20 ENVIRONMENT AVD_FIXTURES=${AVD_FIXTURES})
add_dependencies(augment_tests avd-augment)
# docs/augment.md's h5py composite, run as written, gives the bytes of --store full.
add_test(NAME augment_h5py_composite
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/augment/check_composite.py
                 ${PROJECT_SOURCE_DIR}/docs/augment.md ${AVD_FIXTURES}/augment20-delta ${AVD_FIXTURES}/augment20-full)
set_tests_properties(augment_h5py_composite PROPERTIES FIXTURES_REQUIRED augment20 TIMEOUT ${AVD_TEST_TIMEOUT})

# Learned models (docs/models.md): the pairs of augment20, networks trained a few steps on them and
# on dataset20 by the real training scripts, exported, and run in C++ against PyTorch.
add_test(NAME fixture_pairs20
         COMMAND avd-augment pairs -q --dataset ${AVD_FIXTURES}/augment20-delta --out ${AVD_FIXTURES}/pairs20
                 --per-sequence 8)
set_tests_properties(fixture_pairs20 PROPERTIES FIXTURES_SETUP pairs20 FIXTURES_REQUIRED augment20
                     TIMEOUT ${AVD_TEST_TIMEOUT})
add_test(NAME fixture_models_tiny
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/models/make_parity.py ${AVD_FIXTURES}/pairs20
                 ${AVD_FIXTURES}/augment20-delta ${AVD_FIXTURE_DATASET} ${AVD_FIXTURES}/models-tiny)
set_tests_properties(fixture_models_tiny PROPERTIES FIXTURES_SETUP models_tiny
                     FIXTURES_REQUIRED "pairs20;dataset20" TIMEOUT ${AVD_TEST_TIMEOUT})
avd_add_test(models_tests SOURCES models/models_test.cc DEPS avd_pipeline avd_dataset avd_eval avd_core
             PROPERTIES FIXTURES_REQUIRED models_tiny ENVIRONMENT AVD_FIXTURES=${AVD_FIXTURES})
add_dependencies(models_tests avd-eval)
add_test(NAME models_python_loaders
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/models/check_loaders.py ${AVD_FIXTURES})
set_tests_properties(models_python_loaders PROPERTIES FIXTURES_REQUIRED "models_tiny;augment20;pairs20;dataset20"
                     TIMEOUT ${AVD_TEST_TIMEOUT})
# Checks that run Python only (no C++ of ours runs in them; the fixtures they read are made by
# the tools in fixture tests): the sanitizer suite skips them (scripts/test.sh --sanitize).
set_tests_properties(robustness_doc layers augment_h5py_composite models_python_loaders
                     PROPERTIES LABELS python-only)
