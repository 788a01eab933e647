# Command bodies of the avd-* tools, kept out of main() so tests can call them.
avd_add_library(cli
  SOURCES augment_command.cc build_command.cc eval_command.cc parse.cc probe_command.cc synth_command.cc tool.cc
  PUBLIC_DEPS avd_eval avd_augment avd_dataset avd_synth avd_media avd_core CLI11::CLI11)
