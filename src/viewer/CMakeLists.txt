# fvr view: the viewer (FVR_WITH_VIEWER AUTO/ON/OFF). Two components:
#  fvr_viewer_gl  the display path: GL objects, headless EGL context, mapping shader, CUDA-GL
#                 interop (gl_interop.cu, only with CUDA); no window system, so GPU tests and
#                 benchmarks link it alone.
#  fvr_viewer     the viewer proper: state and input handlers, scripts, the GLFW + Dear ImGui
#                 window, the headless mode, PNG / GIF / MP4 output.
# Sets FVR_HAVE_VIEWER in the parent scope.
set(OpenGL_GL_PREFERENCE GLVND)
find_package(OpenGL COMPONENTS OpenGL EGL)
find_package(glfw3 3.3 CONFIG QUIET)
find_package(Threads REQUIRED)
pkg_check_modules(FVR_IMGUI QUIET IMPORTED_TARGET imgui)
pkg_check_modules(FVR_GIF QUIET IMPORTED_TARGET libgif)
if(NOT FVR_GIF_FOUND)
  find_package(GIF QUIET)
endif()

set(missing "")
if(NOT OpenGL_OpenGL_FOUND)
  list(APPEND missing "OpenGL (libopengl-dev)")
endif()
if(NOT OpenGL_EGL_FOUND)
  list(APPEND missing "EGL (libegl-dev)")
endif()
if(NOT glfw3_FOUND)
  list(APPEND missing "GLFW 3.3 (libglfw3-dev)")
endif()
if(NOT FVR_IMGUI_FOUND)
  list(APPEND missing "Dear ImGui (libimgui-dev)")
endif()
if(NOT FVR_GIF_FOUND AND NOT GIF_FOUND)
  list(APPEND missing "giflib (libgif-dev)")
endif()
if(missing)
  list(JOIN missing ", " missing_text)
  if(FVR_WITH_VIEWER STREQUAL "ON")
    message(FATAL_ERROR "FVR_WITH_VIEWER=ON but the viewer needs: ${missing_text}")
  endif()
  message(STATUS "fvr: viewer 0 (missing: ${missing_text})")
  set(FVR_HAVE_VIEWER 0 PARENT_SCOPE)
  return()
endif()
message(STATUS "fvr: viewer 1")
set(FVR_HAVE_VIEWER 1 PARENT_SCOPE)

fvr_component(fvr_viewer_gl)
target_sources(fvr_viewer_gl PRIVATE gl.cpp egl_context.cpp display.cpp)
target_link_libraries(fvr_viewer_gl PUBLIC fvr_render OpenGL::OpenGL OpenGL::EGL)
if(FVR_HAVE_CUDA)
  find_package(CUDAToolkit REQUIRED)
  target_sources(fvr_viewer_gl PRIVATE gl_interop.cu)
  set_target_properties(fvr_viewer_gl PROPERTIES
    CUDA_ARCHITECTURES "${FVR_CUDA_ARCH_LIST}"
    CUDA_RUNTIME_LIBRARY Shared)
  target_compile_options(fvr_viewer_gl PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:-Xcompiler=-Wall>)
  target_link_libraries(fvr_viewer_gl PRIVATE CUDA::cudart)
else()
  target_sources(fvr_viewer_gl PRIVATE gl_interop_none.cpp)
endif()

fvr_component(fvr_viewer)
target_sources(fvr_viewer PRIVATE core.cpp script.cpp session.cpp frames.cpp headless.cpp
               window.cpp)
if(FVR_GIF_FOUND)
  set(fvr_gif PkgConfig::FVR_GIF)
else()
  set(fvr_gif GIF::GIF)
endif()
target_link_libraries(fvr_viewer PUBLIC fvr_viewer_gl fvr_io fvr_render
                      PRIVATE glfw PkgConfig::FVR_IMGUI ${fvr_gif} Threads::Threads)
