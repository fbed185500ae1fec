fvr_component(fvr_render)
target_sources(fvr_render PRIVATE renderer.cpp)
target_link_libraries(fvr_render PUBLIC fvr_common)
