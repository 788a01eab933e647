avd_add_tool(avd-build SOURCES main.cc DEPS avd_cli)
