# The engine library: pure stages over plain structs. No HTTP, no JSON, no globals, no printing.
# TBB: Embree's tasking system; the renderer bounds its BVH build with a tbb::task_arena.
find_package(TBB REQUIRED)
find_package(PNG REQUIRED)
# Eigen 3 (header-only): the exoskeleton's harmonic fields (engine/styles/exo/harmonic.cpp only).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# Layout (docs/architecture.md): core/ holds the stages every style shares (load, model, congruence,
# sharp edges, camera, ray scene); styles/<name>/ one style each; engine.cpp the facade.
file(GLOB BWTHUMB_ENGINE_SOURCES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/engine.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/core/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/styles/bw/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/styles/exo/*.cpp)
add_library(bwthumb_engine STATIC ${BWTHUMB_ENGINE_SOURCES})
target_include_directories(bwthumb_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                          PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(bwthumb_engine SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(bwthumb_engine
  PUBLIC Threads::Threads
  PRIVATE bwthumb_warnings embree TBB::tbb TinyGLTF::TinyGLTF draco::draco meshoptimizer::meshoptimizer
          opencv_core opencv_imgproc PNG::PNG bwthumb_potrace Eigen3::Eigen)
# Not OpenCV's imgcodecs: its dependencies cost every process ~0.4 s and ~40 MB (src/png_io.h).
