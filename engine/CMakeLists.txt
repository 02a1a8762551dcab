# The engine library: pure stages over plain structs. No HTTP, no JSON, no globals, no printing.
# TBB: Embree's tasking system; the renderer bounds its BVH build with a tbb::task_arena.
find_package(TBB REQUIRED)
find_package(PNG REQUIRED)
# Other input formats (engine/core/load_*.cpp): lib3mf 1.8 for 3MF (its headers include each other
# relative to /usr/include/lib3mf; the shared library brings its own libzip, so not lib3MF.pc's
# -lzip, which would need libzip-dev); tinyobjloader's header implementation is compiled into
# load_obj.cpp (the Debian header package; no runtime library).
find_path(LIB3MF_INCLUDE_DIR Model/COM/NMR_DLLInterfaces.h PATH_SUFFIXES lib3mf REQUIRED)
find_library(LIB3MF_LIBRARY 3MF REQUIRED)
# Layout (docs/architecture.md): core/ holds the stages every style shares (load, model, congruence,
# sharp edges, camera, ray scene); styles/<name>/ one style each; engine.cpp the facade.
file(GLOB BWTHUMB_ENGINE_SOURCES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/engine.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/core/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/styles/bw/*.cpp)
add_library(bwthumb_engine STATIC ${BWTHUMB_ENGINE_SOURCES})
target_include_directories(bwthumb_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                          PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(bwthumb_engine SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS} ${LIB3MF_INCLUDE_DIR})
target_link_libraries(bwthumb_engine
  PUBLIC Threads::Threads
  PRIVATE bwthumb_warnings embree TBB::tbb TinyGLTF::TinyGLTF draco::draco meshoptimizer::meshoptimizer
          opencv_core opencv_imgproc PNG::PNG bwthumb_potrace ${LIB3MF_LIBRARY})
# Not OpenCV's imgcodecs: its dependencies cost every process ~0.4 s and ~40 MB (src/png_io.h).
