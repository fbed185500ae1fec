fvr_test(test_io LIBS fvr_io fvr_common SOURCES test_io.cpp LABELS io)
target_link_libraries(test_io PRIVATE ZLIB::ZLIB PNG::PNG)
