# The fvr command end to end: errors (one line, no partial output) and the subcommands.
add_test(NAME cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli.sh $<TARGET_FILE:fvr_cli>
         ${CMAKE_CURRENT_BINARY_DIR}/cli_tmp)
set_tests_properties(cli PROPERTIES LABELS cpu TIMEOUT 180)
# Hostile and broken input end to end: the shared hostile files, input overwrites, bounds of
# geometry and options, outputs that stay whole under SIGTERM and concurrent writers.
add_test(NAME hostile COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_hostile.sh
         $<TARGET_FILE:fvr_cli> ${CMAKE_CURRENT_BINARY_DIR}/hostile_tmp
         ${CMAKE_SOURCE_DIR}/../shared/hostile ${FVR_TEST_DATA_DIR})
set_tests_properties(hostile PROPERTIES LABELS cpu TIMEOUT 300)
