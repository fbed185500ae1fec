fvr_component(fvr_io)
# ITK stays inside itk_io.cpp: its headers are slow to compile.
target_sources(fvr_io PRIVATE itk_io.cpp vti_reader.cpp raw_io.cpp png_io.cpp intensity_map.cpp
               io_common.cpp header_check.cpp)
# Readers run in a child process (crash and hang containment).
target_sources(fvr_io PRIVATE isolation.cpp)
target_link_libraries(fvr_io PUBLIC fvr_common PRIVATE ${ITK_LIBRARIES} pugixml::pugixml
                      ZLIB::ZLIB PNG::PNG)
target_include_directories(fvr_io SYSTEM PRIVATE ${ITK_INCLUDE_DIRS})
