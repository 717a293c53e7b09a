# lanercnn_input: the model-input contract (the grid, windows of grid states)
# and the one resampler that puts timed states on the grid. It needs only the
# standard library, so the dataset readers, the engine, the trainer and the
# server all share it from the bottom of the module graph.
lanercnn_add_library(lanercnn_input ${CMAKE_CURRENT_SOURCE_DIR})
