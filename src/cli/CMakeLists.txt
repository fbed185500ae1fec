add_executable(fvr_cli main.cpp cli_common.cpp progress.cpp cmd_render.cpp cmd_phantom.cpp
               cmd_info.cpp cmd_bench.cpp)
set_target_properties(fvr_cli PROPERTIES OUTPUT_NAME fvr RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_include_directories(fvr_cli PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_BINARY_DIR}/generated)
target_compile_options(fvr_cli PRIVATE -Wall -Wextra)
target_link_libraries(fvr_cli PRIVATE fvr CLI11::CLI11 nlohmann_json::nlohmann_json)
