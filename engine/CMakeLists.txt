# The engine library: pure stages over plain structs. No HTTP, no JSON, no globals, no printing.
# TBB: Embree's tasking system; the renderer bounds its BVH build with a tbb::task_arena.
find_package(TBB REQUIRED)
file(GLOB BWTHUMB_ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(bwthumb_engine STATIC ${BWTHUMB_ENGINE_SOURCES})
target_include_directories(bwthumb_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                          PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(bwthumb_engine SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(bwthumb_engine
  PUBLIC Threads::Threads
  PRIVATE bwthumb_warnings embree TBB::tbb TinyGLTF::TinyGLTF draco::draco meshoptimizer::meshoptimizer
          ${OpenCV_LIBS} bwthumb_potrace)
