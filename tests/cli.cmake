# The fvr command end to end: errors (one line, no partial output) and the subcommands.
add_test(NAME cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli.sh $<TARGET_FILE:fvr_cli>
         ${CMAKE_CURRENT_BINARY_DIR}/cli_tmp)
set_tests_properties(cli PROPERTIES LABELS cpu TIMEOUT 180)
