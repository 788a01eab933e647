add_subdirectory(avd-probe)
