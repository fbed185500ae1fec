fvr_test(test_io LIBS fvr_io fvr_common SOURCES test_io.cpp LABELS io)
target_link_libraries(test_io PRIVATE ZLIB::ZLIB PNG::PNG)
fvr_test(test_header_check LIBS fvr_io fvr_common SOURCES test_header_check.cpp LABELS io)
target_link_libraries(test_header_check PRIVATE ZLIB::ZLIB)
target_compile_definitions(test_header_check PRIVATE
                           FVR_TEST_HOSTILE_DIR="${CMAKE_SOURCE_DIR}/../shared/hostile")
