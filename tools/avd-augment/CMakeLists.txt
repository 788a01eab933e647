avd_add_tool(avd-augment SOURCES main.cc DEPS avd_cli)
