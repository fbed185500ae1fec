fvr_component(fvr_render)
target_sources(fvr_render PRIVATE renderer.cpp)
if(NOT FVR_HAVE_CUDA)
  target_sources(fvr_render PRIVATE cuda_none.cpp)  # fvr/cuda.hpp without devices
endif()
target_link_libraries(fvr_render PUBLIC fvr_common)
