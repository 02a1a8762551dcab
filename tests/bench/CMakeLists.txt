find_package(benchmark REQUIRED)
file(GLOB BWTHUMB_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(BWTHUMB_BENCH_SOURCES)
  add_executable(bwthumb_bench ${BWTHUMB_BENCH_SOURCES})
  target_link_libraries(bwthumb_bench PRIVATE bwthumb_test_support benchmark::benchmark bwthumb_warnings)
endif()

# Measurement helper for scripts/bench.sh: the Embree floor, image agreement, the DoG+Potrace baseline.
add_executable(bwthumb_benchtool ${CMAKE_CURRENT_SOURCE_DIR}/tools/bwthumb_benchtool.cpp)
target_include_directories(bwthumb_benchtool SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(bwthumb_benchtool PRIVATE bwthumb_api bwthumb_engine embree bwthumb_potrace ${OpenCV_LIBS}
                      bwthumb_warnings)
