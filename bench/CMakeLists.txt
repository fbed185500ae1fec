# Benchmarks and measurement tools. They use the public API only.
add_executable(fvr_accuracy accuracy.cpp)
target_link_libraries(fvr_accuracy PRIVATE fvr_benchlib fvr_render fvr_phantom fvr_io fvr_common)
# The cost of reading in a child process (crash and hang containment) against in-process.
add_executable(fvr_read_isolation read_isolation.cpp)
target_link_libraries(fvr_read_isolation PRIVATE fvr_io fvr_common)
