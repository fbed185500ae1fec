# CUDA backend: CPU vs GPU agreement for every filter and option, analytic accuracy, batches,
# memory errors. Built wherever nvcc is found; every test skips with a message without a GPU.
# Links no fvr_io, so the binary runs on a GPU machine without ITK.
fvr_test(test_cuda LIBS fvr_render fvr_phantom fvr_common SOURCES test_cuda.cpp LABELS cuda)
