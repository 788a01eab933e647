avd_add_tool(avd-probe SOURCES main.cc DEPS avd_cli)
