find_package(GTest REQUIRED)
find_package(ZLIB REQUIRED)  # tests/support/format_writers.cpp: CRC-32 of hand-made 3MF packages
include(GoogleTest)

# Test support: synthetic model generation (tinygltf writer, Draco and meshopt encoders).
file(GLOB BWTHUMB_TEST_SUPPORT CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/support/*.cpp)
add_library(bwthumb_test_support STATIC ${BWTHUMB_TEST_SUPPORT})
target_include_directories(bwthumb_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_include_directories(bwthumb_test_support SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(bwthumb_test_support PUBLIC bwthumb_engine GTest::gtest ${OpenCV_LIBS}
                      PRIVATE bwthumb_warnings TinyGLTF::TinyGLTF draco::draco meshoptimizer::meshoptimizer
                              nlohmann_json::nlohmann_json ZLIB::ZLIB)
target_compile_definitions(bwthumb_test_support PUBLIC
  BWTHUMB_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  BWTHUMB_TEST_OUTPUT_DIR="${CMAKE_BINARY_DIR}/test-output"
  BWTHUMB_DEFAULT_CORPUS="${PROJECT_SOURCE_DIR}/../shared/corpus")

# Unit tests: one binary, tests discovered into CTest.
file(GLOB BWTHUMB_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
add_executable(bwthumb_unit_tests ${BWTHUMB_UNIT_TESTS})
target_link_libraries(bwthumb_unit_tests PRIVATE bwthumb_test_support bwthumb_api GTest::gtest_main bwthumb_warnings)
# The only CGAL unit of the tests (the fill style's printable checks): an object library so that
# CGAL's flags (-frounding-math) reach no other test source.
find_package(CGAL 5.5 REQUIRED)
add_library(bwthumb_unit_cgal OBJECT ${CMAKE_CURRENT_SOURCE_DIR}/unit_cgal/fill_printable_cgal_test.cpp)
target_link_libraries(bwthumb_unit_cgal PRIVATE bwthumb_test_support CGAL::CGAL bwthumb_warnings)
target_link_libraries(bwthumb_unit_tests PRIVATE bwthumb_unit_cgal)
gtest_discover_tests(bwthumb_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# ThreadSanitizer builds (scripts/tsan.sh) run only the unit tests of the threads a job starts
# itself; this binary holds the six sources that have them instead of compiling every unit test
# (and the CGAL one) under TSan. CTest names: threads.SUITE.NAME, label threads, registered in TSan
# builds only; elsewhere the target exists (excluded from "all") so that a normal tree can check
# it links.
set(BWTHUMB_THREAD_TEST_SOURCES engine_test model_test patches_test prepared_test realise_pipeline_test render_test)
list(TRANSFORM BWTHUMB_THREAD_TEST_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/unit/)
list(TRANSFORM BWTHUMB_THREAD_TEST_SOURCES APPEND .cpp)
if(BWTHUMB_TSAN)
  add_executable(bwthumb_thread_tests ${BWTHUMB_THREAD_TEST_SOURCES})
else()
  add_executable(bwthumb_thread_tests EXCLUDE_FROM_ALL ${BWTHUMB_THREAD_TEST_SOURCES})
endif()
target_link_libraries(bwthumb_thread_tests PRIVATE bwthumb_test_support bwthumb_api GTest::gtest_main bwthumb_warnings)
if(BWTHUMB_TSAN)
  gtest_discover_tests(bwthumb_thread_tests TEST_PREFIX "threads." DISCOVERY_TIMEOUT 60 PROPERTIES LABELS threads)
endif()

# HTTP tests against a real server on loopback.
file(GLOB BWTHUMB_HTTP_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/http/*.cpp)
if(BWTHUMB_HTTP_TESTS)
  add_executable(bwthumb_http_tests ${BWTHUMB_HTTP_TESTS})
  target_link_libraries(bwthumb_http_tests PRIVATE bwthumb_test_support bwthumb_server_lib GTest::gtest_main bwthumb_warnings)
  target_compile_definitions(bwthumb_http_tests PRIVATE BWTHUMB_SERVER_BIN="$<TARGET_FILE:bwthumb-server>"
                                                        BWTHUMB_CLI_BIN="$<TARGET_FILE:bwthumb>")
  target_link_libraries(bwthumb_http_tests PRIVATE nlohmann_json::nlohmann_json)
  add_dependencies(bwthumb_http_tests bwthumb-server bwthumb)
  gtest_discover_tests(bwthumb_http_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS http)
endif()

if(BWTHUMB_FUZZ)
  add_subdirectory(fuzz)
endif()

if(BWTHUMB_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# The decision records (docs/decisions/): index up to date, IDs unique and on one scheme, cited
# tests exist, every D-... reference in the repository names a decision.
add_test(NAME decisions_index COMMAND python3 ${PROJECT_SOURCE_DIR}/scripts/decisions.py --check)
set_tests_properties(decisions_index PROPERTIES LABELS docs)

# Deployment files (deploy/): static checks against the repository, Debian 12 and the built server.
# Exit 77 = skipped (not a Debian host / no PyYAML).
add_test(NAME deploy_files COMMAND python3 ${PROJECT_SOURCE_DIR}/tests/deploy/check_deploy.py
         --repo ${PROJECT_SOURCE_DIR} --server $<TARGET_FILE:bwthumb-server>)
set_tests_properties(deploy_files PROPERTIES LABELS deploy SKIP_RETURN_CODE 77)
add_test(NAME deploy_k8s COMMAND python3 ${PROJECT_SOURCE_DIR}/tests/deploy/check_k8s.py
         --repo ${PROJECT_SOURCE_DIR} --server $<TARGET_FILE:bwthumb-server>)
set_tests_properties(deploy_k8s PROPERTIES LABELS deploy SKIP_RETURN_CODE 77)
# The work-queue backfill of the whole corpus against a real redis-server on loopback (one worker
# SIGKILLed mid-run; ~30 s). Exit 77 = skipped (no redis-server or corpus).
add_test(NAME backfill_queue COMMAND python3 ${PROJECT_SOURCE_DIR}/tests/deploy/queue_backfill.py
         --cli $<TARGET_FILE:bwthumb> --corpus ${PROJECT_SOURCE_DIR}/../shared/corpus)
set_tests_properties(backfill_queue PROPERTIES LABELS deploy SKIP_RETURN_CODE 77 TIMEOUT 600)
# Three servers sharing one real redis-server on loopback (redis_url): result cache, models and
# jobs across instances, then redis-server SIGKILLed (local-only, one warning each) and restarted
# (sharing resumes); ~20 s. Exit 77 = skipped (no redis-server).
add_test(NAME shared_redis COMMAND python3 ${PROJECT_SOURCE_DIR}/tests/deploy/shared_redis.py
         --server $<TARGET_FILE:bwthumb-server>)
set_tests_properties(shared_redis PROPERTIES LABELS deploy SKIP_RETURN_CODE 77 TIMEOUT 300)

# The playground page in headless Chromium (python3-selenium; scripts/install-deps.sh --tests).
# Exit 77 = skipped (no browser, driver or corpus). Screenshots: build/browser/*.png.
add_test(NAME browser_playground COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/browser/playground_test.py
         --server $<TARGET_FILE:bwthumb-server> --corpus ${PROJECT_SOURCE_DIR}/../shared/corpus
         --out ${CMAKE_BINARY_DIR}/browser)
set_tests_properties(browser_playground PROPERTIES LABELS browser SKIP_RETURN_CODE 77 TIMEOUT 300)
