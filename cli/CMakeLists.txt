file(GLOB BWTHUMB_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(bwthumb ${BWTHUMB_CLI_SOURCES})
target_include_directories(bwthumb SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(bwthumb PRIVATE bwthumb_api bwthumb_warnings ${OpenCV_LIBS})
