file(GLOB BWTHUMB_SERVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER BWTHUMB_SERVER_SOURCES EXCLUDE REGEX ".*/main\\.cpp$")
# api/openapi.json is embedded so the binary serves it without the source tree.
set(BWTHUMB_OPENAPI_JSON ${PROJECT_SOURCE_DIR}/api/openapi.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${BWTHUMB_OPENAPI_JSON})
file(READ ${BWTHUMB_OPENAPI_JSON} BWTHUMB_OPENAPI_TEXT)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/openapi_embed.cpp.tmp
  "namespace bwthumb::server { extern const char* const kOpenApiText; const char* const kOpenApiText = R\"bwthumb_openapi(${BWTHUMB_OPENAPI_TEXT})bwthumb_openapi\"; }\n")
configure_file(${CMAKE_CURRENT_BINARY_DIR}/openapi_embed.cpp.tmp ${CMAKE_CURRENT_BINARY_DIR}/openapi_embed.cpp COPYONLY)
# The playground page (GET /, /playground) is embedded the same way: no file is read at run time.
set(BWTHUMB_PLAYGROUND_HTML ${CMAKE_CURRENT_SOURCE_DIR}/playground/playground.html)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${BWTHUMB_PLAYGROUND_HTML})
file(READ ${BWTHUMB_PLAYGROUND_HTML} BWTHUMB_PLAYGROUND_TEXT)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/playground_embed.cpp.tmp
  "namespace bwthumb::server { extern const char* const kPlaygroundHtml; const char* const kPlaygroundHtml = R\"bwthumb_page(${BWTHUMB_PLAYGROUND_TEXT})bwthumb_page\"; }\n")
configure_file(${CMAKE_CURRENT_BINARY_DIR}/playground_embed.cpp.tmp ${CMAKE_CURRENT_BINARY_DIR}/playground_embed.cpp COPYONLY)
# hiredis (libhiredis-dev): the shared store of several instances (redis_url, shared_store.h).
add_library(bwthumb_server_lib STATIC ${BWTHUMB_SERVER_SOURCES} ${CMAKE_CURRENT_BINARY_DIR}/openapi_embed.cpp
            ${CMAKE_CURRENT_BINARY_DIR}/playground_embed.cpp)
target_include_directories(bwthumb_server_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(bwthumb_server_lib PUBLIC bwthumb_api PkgConfig::HTTPLIB OpenSSL::Crypto PRIVATE bwthumb_hiredis bwthumb_warnings)
add_executable(bwthumb-server ${CMAKE_CURRENT_SOURCE_DIR}/src/main.cpp)
target_link_libraries(bwthumb-server PRIVATE bwthumb_server_lib bwthumb_warnings)
