add_executable(fvr_cli main.cpp cli_common.cpp progress.cpp cmd_render.cpp cmd_phantom.cpp
               cmd_info.cpp cmd_bench.cpp cmd_view.cpp)
set_target_properties(fvr_cli PROPERTIES OUTPUT_NAME fvr RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_include_directories(fvr_cli PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_BINARY_DIR}/generated)
target_compile_options(fvr_cli PRIVATE -Wall -Wextra)
target_link_libraries(fvr_cli PRIVATE fvr CLI11::CLI11)
if(FVR_HAVE_JSON)
  target_link_libraries(fvr_cli PRIVATE nlohmann_json::nlohmann_json)  # fvr bench --json
endif()
if(FVR_HAVE_VIEWER)
  target_link_libraries(fvr_cli PRIVATE fvr_viewer)
  target_compile_definitions(fvr_cli PRIVATE FVR_HAVE_VIEWER=1)
endif()
