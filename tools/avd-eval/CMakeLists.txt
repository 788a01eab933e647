avd_add_tool(avd-eval SOURCES main.cc DEPS avd_cli)
