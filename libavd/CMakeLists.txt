# Layers, lowest first (design §2, docs/architecture.md). A module may use only those above it
# in this list.
add_subdirectory(core)
add_subdirectory(media)
add_subdirectory(lidar)
add_subdirectory(stereo)
add_subdirectory(synth)
add_subdirectory(pipeline)
add_subdirectory(dataset)
add_subdirectory(augment)
add_subdirectory(eval)
add_subdirectory(cli)
