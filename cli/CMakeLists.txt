file(GLOB BWTHUMB_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(bwthumb ${BWTHUMB_CLI_SOURCES})
target_include_directories(bwthumb SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
find_package(PNG REQUIRED)
# hiredis (libhiredis-dev): `batch --queue`, the Redis work queue of the backfill (redis_queue.h).
# The version goes into every batch manifest (manifest.h kEngineVersion): bump it when the
# rendering changes, and resumed backfills render everything again.
target_compile_definitions(bwthumb PRIVATE BWTHUMB_VERSION="${PROJECT_VERSION}")
# OpenCV core/imgproc only (the gallery montage); PNG via libpng, not imgcodecs (engine/core/png_io.h).
target_link_libraries(bwthumb PRIVATE bwthumb_api bwthumb_warnings opencv_core opencv_imgproc PNG::PNG
                                      bwthumb_hiredis bwthumb_crypto)
