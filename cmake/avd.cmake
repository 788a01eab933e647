# Helpers shared by every target of the suite.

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
  target_include_directories(${target} PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/include)
  target_link_libraries(${target} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  avd_warnings(${target})
endfunction()

# avd_add_tool(avd-<name> SOURCES ... DEPS ...): a thin executable (CLI11 -> options -> library).
function(avd_add_tool name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  avd_warnings(${name})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endfunction()
