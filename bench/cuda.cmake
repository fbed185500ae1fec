# The standalone CUDA benchmark (no ITK, so it runs on a GPU machine without the I/O libraries).
add_executable(fvr_bench_cuda ${CMAKE_SOURCE_DIR}/bench/bench_cuda.cpp)
target_include_directories(fvr_bench_cuda PRIVATE ${CMAKE_SOURCE_DIR}/src
                           ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(fvr_bench_cuda PRIVATE fvr_render fvr_phantom fvr_common)
target_compile_options(fvr_bench_cuda PRIVATE -Wall -Wextra)
set_target_properties(fvr_bench_cuda PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
