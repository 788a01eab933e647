# Fuzz targets (docs/fuzzing.md). Each fuzz_<name>.cc defines LLVMFuzzerTestOneInput on one
# library entry point. Built two ways:
#  - AVD_FUZZ=ON (clang): fuzz_<name> linked with libFuzzer, in bin/ (scripts/fuzz.sh);
#  - otherwise: fuzz_<name>_replay, the same code with replay_main.cc, and CTests that replay the
#    committed corpus/<name>/ and every regressions/<name>/* file through it.
set(AVD_FUZZ_NAMES lvx manifest masks predictions zed dataset)
set(AVD_FUZZ_DEPS_lvx avd_lidar)
set(AVD_FUZZ_DEPS_manifest avd_dataset)
set(AVD_FUZZ_DEPS_masks avd_dataset)
set(AVD_FUZZ_DEPS_predictions avd_eval)
set(AVD_FUZZ_DEPS_zed avd_stereo)
set(AVD_FUZZ_DEPS_dataset avd_dataset)

add_library(avd_fuzz_support STATIC fuzz_support.cc)
target_link_libraries(avd_fuzz_support PUBLIC avd_core)
target_include_directories(avd_fuzz_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
avd_warnings(avd_fuzz_support)

# regressions/OPEN lists "<name>/<file>  why" for inputs whose library bug is not fixed yet:
# their tests are registered but DISABLED (ctest lists them as not run) until the line goes.
set(open_inputs "")
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/OPEN)
  file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/OPEN open_lines REGEX "^[^# \t]")
  foreach(line IN LISTS open_lines)
    string(REGEX REPLACE "[ \t].*" "" input "${line}")
    list(APPEND open_inputs ${input})
  endforeach()
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/OPEN)
endif()

foreach(name IN LISTS AVD_FUZZ_NAMES)
  if(AVD_FUZZ)
    add_executable(fuzz_${name} fuzz_${name}.cc)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
    set(target fuzz_${name})
  else()
    add_executable(fuzz_${name}_replay fuzz_${name}.cc replay_main.cc)
    set(target fuzz_${name}_replay)
    add_test(NAME fuzz_corpus_${name} COMMAND ${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(fuzz_corpus_${name} PROPERTIES TIMEOUT ${AVD_TEST_TIMEOUT})
    file(GLOB inputs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name}/*)
    foreach(input IN LISTS inputs)
      get_filename_component(file ${input} NAME)
      add_test(NAME fuzz_regression_${name}_${file} COMMAND ${target} ${input})
      set_tests_properties(fuzz_regression_${name}_${file} PROPERTIES TIMEOUT ${AVD_TEST_TIMEOUT})
      if("${name}/${file}" IN_LIST open_inputs)
        set_tests_properties(fuzz_regression_${name}_${file} PROPERTIES DISABLED TRUE)
      endif()
    endforeach()
  endif()
  target_link_libraries(${target} PRIVATE avd_fuzz_support ${AVD_FUZZ_DEPS_${name}})
  avd_warnings(${target})
endforeach()
