find_package(benchmark REQUIRED)
file(GLOB BWTHUMB_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(BWTHUMB_BENCH_SOURCES)
  add_executable(bwthumb_bench ${BWTHUMB_BENCH_SOURCES})
  # bwthumb_server_lib: worker_pool_bench.cpp measures the server's idle trim.
  target_link_libraries(bwthumb_bench PRIVATE bwthumb_test_support bwthumb_server_lib benchmark::benchmark
                        bwthumb_warnings)
endif()

# Measurement helper for scripts/bench.sh: the Embree floor, image agreement, the DoG+Potrace baseline.
add_executable(bwthumb_benchtool ${CMAKE_CURRENT_SOURCE_DIR}/tools/bwthumb_benchtool.cpp
               ${CMAKE_CURRENT_SOURCE_DIR}/tools/quality.cpp)
target_include_directories(bwthumb_benchtool SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(bwthumb_benchtool PRIVATE bwthumb_api bwthumb_engine embree bwthumb_potrace ${OpenCV_LIBS}
                      bwthumb_warnings)

# Picture quality (issue #12, docs/perf/quality.md): the corpus-wide figures may not get worse than
# the committed docs/perf/quality.json. Exit 77 = skipped (no corpus beside the repository).
add_test(NAME quality_corpus COMMAND python3 ${PROJECT_SOURCE_DIR}/scripts/quality.py
         --bin $<TARGET_FILE_DIR:bwthumb_benchtool> --out ${CMAKE_BINARY_DIR}/quality-test
         --check ${PROJECT_SOURCE_DIR}/docs/perf/quality.json)
set_tests_properties(quality_corpus PROPERTIES LABELS quality SKIP_RETURN_CODE 77 TIMEOUT 600)
