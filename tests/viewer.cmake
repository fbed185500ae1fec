# The viewer (fvr view): arcball math and input handlers, the mapping shader against the
# library's CPU mapping on a headless EGL context, and the whole display path against
# fvr render, headless and in a window under Xvfb (test_viewer.sh). On a GPU machine the
# CUDA-OpenGL interop path against the CPU path, with its display time (test_viewer_interop;
# scripts/gpu-viewer.sh). Label: viewer.
if(FVR_HAVE_VIEWER)
  fvr_test(test_viewer_arcball LIBS fvr_viewer fvr_phantom SOURCES test_viewer_arcball.cpp
           LABELS viewer)
  fvr_test(test_viewer_gl LIBS fvr_viewer_gl fvr_io fvr_phantom SOURCES test_viewer_gl.cpp
           LABELS viewer)
  pkg_check_modules(FVR_TEST_GIF REQUIRED IMPORTED_TARGET libgif)
  add_executable(test_viewer_imgtool test_viewer_imgtool.cpp)
  target_link_libraries(test_viewer_imgtool PRIVATE PNG::PNG PkgConfig::FVR_TEST_GIF)
  add_test(NAME viewer_cli
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_viewer.sh $<TARGET_FILE:fvr_cli>
                   $<TARGET_FILE:test_viewer_imgtool> ${CMAKE_CURRENT_BINARY_DIR}/viewer_tmp)
  set_tests_properties(viewer_cli PROPERTIES LABELS viewer TIMEOUT 300)
  if(FVR_HAVE_CUDA)
    fvr_test(test_viewer_interop LIBS fvr_viewer_gl fvr_io fvr_phantom SOURCES test_viewer_interop.cpp
             LABELS "viewer;cuda")
    target_link_options(test_viewer_interop PRIVATE -Wl,--as-needed)  # few libraries to carry
  endif()
endif()
