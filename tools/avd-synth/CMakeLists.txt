avd_add_tool(avd-synth SOURCES main.cc DEPS avd_cli)
