# Benchmarks: tools that time the library; the scripts in scripts/bench-*.sh compare them with
# baselines measured in the same run.
avd_add_tool(avd-bench-decode SOURCES bench_decode.cc DEPS avd_cli)
avd_add_tool(avd-bench-augment SOURCES bench_augment.cc DEPS avd_cli)
avd_add_tool(avd-bench-onset SOURCES bench_onset.cc DEPS avd_cli)
