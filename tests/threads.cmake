# Renderers made, used and destroyed from several threads at once (FFTW's planner lock); run
# under ThreadSanitizer by scripts/tsan.sh. It wraps FFTW's planner calls, found through dlsym.
fvr_test(test_threads LIBS fvr_render ${CMAKE_DL_LIBS} SOURCES test_threads.cpp LABELS cpu)
