fvr_component(fvr_phantom)
target_sources(fvr_phantom PRIVATE phantom.cpp)
target_link_libraries(fvr_phantom PUBLIC fvr_common)
