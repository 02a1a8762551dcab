# The engine library: pure stages over plain structs. No HTTP, no JSON, no globals, no printing.
# TBB: Embree's tasking system; the renderer bounds its BVH build with a tbb::task_arena.
find_package(TBB REQUIRED)
find_package(PNG REQUIRED)
# Eigen 3 (header-only): the exoskeleton's harmonic fields (engine/styles/exo/harmonic.cpp only).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# Other input formats (engine/core/load_*.cpp): lib3mf 1.8 for 3MF (its headers include each other
# relative to /usr/include/lib3mf; the shared library brings its own libzip, so not lib3MF.pc's
# -lzip, which would need libzip-dev); tinyobjloader's header implementation is compiled into
# load_obj.cpp (the Debian header package; no runtime library).
find_path(LIB3MF_INCLUDE_DIR Model/COM/NMR_DLLInterfaces.h PATH_SUFFIXES lib3mf REQUIRED)
find_library(LIB3MF_LIBRARY 3MF REQUIRED)
# lib3MF is not linked: core/load_3mf.cpp loads it by its soname on the first 3MF input (D-format-8).
execute_process(COMMAND readelf -d ${LIB3MF_LIBRARY} OUTPUT_VARIABLE BWTHUMB_LIB3MF_DYNAMIC ERROR_QUIET)
string(REGEX MATCH "soname: \\[([^]]+)\\]" _ "${BWTHUMB_LIB3MF_DYNAMIC}")
set(BWTHUMB_LIB3MF_SONAME "${CMAKE_MATCH_1}")
if(NOT BWTHUMB_LIB3MF_SONAME)
  get_filename_component(BWTHUMB_LIB3MF_SONAME ${LIB3MF_LIBRARY} NAME)
endif()
# Layout (docs/architecture.md): core/ holds the stages every style shares (load, model, congruence,
# sharp edges, camera, ray scene); styles/<name>/ one style each; engine.cpp the facade.
file(GLOB BWTHUMB_ENGINE_SOURCES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/engine.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/core/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/styles/bw/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/styles/exo/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/styles/fill/*.cpp)
# The fill style's library-heavy units are object libraries of their own (below).
list(FILTER BWTHUMB_ENGINE_SOURCES EXCLUDE REGEX "/styles/fill/(volume|ransac|analysis)\\.cpp$")
add_library(bwthumb_engine STATIC ${BWTHUMB_ENGINE_SOURCES})
set_property(SOURCE ${CMAKE_CURRENT_SOURCE_DIR}/core/load_3mf.cpp APPEND PROPERTY COMPILE_DEFINITIONS
             BWTHUMB_LIB3MF_SONAME="${BWTHUMB_LIB3MF_SONAME}")
target_include_directories(bwthumb_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                          PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(bwthumb_engine SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS} ${LIB3MF_INCLUDE_DIR})
target_link_libraries(bwthumb_engine
  PUBLIC Threads::Threads
  PRIVATE bwthumb_warnings embree TBB::tbb TinyGLTF::TinyGLTF bwthumb_draco meshoptimizer::meshoptimizer
          opencv_core opencv_imgproc PNG::PNG bwthumb_potrace Eigen3::Eigen ${CMAKE_DL_LIBS})
# Not OpenCV's imgcodecs: its dependencies cost every process ~0.4 s and ~40 MB (src/png_io.h).

# The fill style (styles/fill): OpenVDB only in styles/fill/volume.cpp, CGAL only in
# styles/fill/ransac.cpp, Eigen only in styles/fill/analysis.cpp. Each is an object library of its
# own so that their flags (CGAL's -frounding-math, include paths) reach no other translation unit.
# Debian's FindOpenVDB.cmake (/usr/lib/x86_64-linux-gnu/cmake/OpenVDB) insists on Boost's iostreams
# CMake package, which no header we include needs; the shared library carries its own dependencies
# (Blosc, zlib), so the library plus Imath (whose half-float table the headers use) is enough.
find_path(OPENVDB_INCLUDE_DIR openvdb/openvdb.h REQUIRED)
find_library(OPENVDB_LIBRARY openvdb REQUIRED)
find_library(IMATH_LIBRARY NAMES Imath-3_1 Imath REQUIRED)  # OpenVDB's half type (inline in headers)
find_package(CGAL 5.5 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
set(BWTHUMB_FILL_HEAVY_volume ${CMAKE_CURRENT_SOURCE_DIR}/styles/fill/volume.cpp)
set(BWTHUMB_FILL_HEAVY_ransac ${CMAKE_CURRENT_SOURCE_DIR}/styles/fill/ransac.cpp)
set(BWTHUMB_FILL_HEAVY_analysis ${CMAKE_CURRENT_SOURCE_DIR}/styles/fill/analysis.cpp)
foreach(part volume ransac analysis)
  add_library(bwthumb_fill_${part} OBJECT ${BWTHUMB_FILL_HEAVY_${part}})
  target_include_directories(bwthumb_fill_${part} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include
                                                          ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(bwthumb_fill_${part} PRIVATE bwthumb_warnings)
  target_link_libraries(bwthumb_engine PRIVATE bwthumb_fill_${part})
endforeach()
target_include_directories(bwthumb_fill_volume SYSTEM PRIVATE ${OPENVDB_INCLUDE_DIR})
target_link_libraries(bwthumb_fill_volume PRIVATE TBB::tbb)
target_link_libraries(bwthumb_fill_ransac PRIVATE CGAL::CGAL)
target_link_libraries(bwthumb_fill_analysis PRIVATE Eigen3::Eigen)
target_link_libraries(bwthumb_engine PRIVATE ${OPENVDB_LIBRARY} ${IMATH_LIBRARY})
