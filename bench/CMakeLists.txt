# Benchmarks and measurement tools. They use the public API only.
add_executable(fvr_accuracy accuracy.cpp)
target_link_libraries(fvr_accuracy PRIVATE fvr_render fvr_phantom fvr_common)
