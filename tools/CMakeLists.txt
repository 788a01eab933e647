add_subdirectory(avd-probe)
add_subdirectory(avd-synth)
add_subdirectory(avd-build)
add_subdirectory(avd-eval)
