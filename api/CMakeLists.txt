# Request parameters, validation, error codes -> HTTP statuses, JSON views, OpenAPI document.
file(GLOB BWTHUMB_API_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(bwthumb_api STATIC ${BWTHUMB_API_SOURCES})
target_include_directories(bwthumb_api PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(bwthumb_api PUBLIC bwthumb_engine nlohmann_json::nlohmann_json PRIVATE bwthumb_warnings)
