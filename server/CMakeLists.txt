file(GLOB BWTHUMB_SERVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER BWTHUMB_SERVER_SOURCES EXCLUDE REGEX ".*/main\\.cpp$")
# bwthumbEmbed(FILE SYMBOL OUT): FILE becomes `extern const char SYMBOL[]` (NUL-terminated) in OUT, so
# the binary serves it without the source tree and reads no file at run time. A byte array, not a
# string literal: clang's -Woverlength-strings (-Werror in CI) rejects literals over 65,536 bytes and
# api/openapi.json is larger.
function(bwthumbEmbed file symbol out)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${file})
  file(READ ${file} hex HEX)
  string(REGEX REPLACE "([0-9a-f][0-9a-f])" "'\\\\x\\1'," bytes "${hex}")
  file(WRITE ${out}.tmp
    "namespace bwthumb::server {\nextern const char ${symbol}[];\nconst char ${symbol}[] = {\n${bytes}0};\n}\n")
  configure_file(${out}.tmp ${out} COPYONLY)
endfunction()
bwthumbEmbed(${PROJECT_SOURCE_DIR}/api/openapi.json kOpenApiText ${CMAKE_CURRENT_BINARY_DIR}/openapi_embed.cpp)
# The playground page (GET /, /playground) is embedded the same way.
bwthumbEmbed(${CMAKE_CURRENT_SOURCE_DIR}/playground/playground.html kPlaygroundHtml
             ${CMAKE_CURRENT_BINARY_DIR}/playground_embed.cpp)
# hiredis (libhiredis-dev): the shared store of several instances (redis_url, shared_store.h).
add_library(bwthumb_server_lib STATIC ${BWTHUMB_SERVER_SOURCES} ${CMAKE_CURRENT_BINARY_DIR}/openapi_embed.cpp
            ${CMAKE_CURRENT_BINARY_DIR}/playground_embed.cpp)
target_include_directories(bwthumb_server_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(bwthumb_server_lib PUBLIC bwthumb_api PkgConfig::HTTPLIB OpenSSL::Crypto PRIVATE bwthumb_hiredis bwthumb_warnings)
add_executable(bwthumb-server ${CMAKE_CURRENT_SOURCE_DIR}/src/main.cpp)
target_link_libraries(bwthumb-server PRIVATE bwthumb_server_lib bwthumb_warnings)
