add_subdirectory(avd-probe)
add_subdirectory(avd-synth)
