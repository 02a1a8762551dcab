# libFuzzer targets (BWTHUMB_FUZZ=ON, clang only): see scripts/fuzz.sh and docs/reliability.md.
# The whole build is compiled with -fsanitize=fuzzer-no-link,address,undefined (top-level
# CMakeLists.txt); only these executables link the libFuzzer driver.
# gltf: the whole loader; prepass, accessors, draco, meshopt: one loader part each, fast.
# stl, obj, ply, off, 3mf: the other input formats (hinted); model: loadModel's sniffing, no hint.
foreach(target gltf prepass accessors draco meshopt params upload head stl obj ply off 3mf model)
  add_executable(fuzz_${target} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${target}.cpp)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_${target} PRIVATE bwthumb_warnings)
endforeach()
foreach(target gltf prepass accessors draco meshopt stl obj ply off 3mf model)
  target_link_libraries(fuzz_${target} PRIVATE bwthumb_engine)
endforeach()
target_link_libraries(fuzz_params PRIVATE bwthumb_api)
target_link_libraries(fuzz_upload PRIVATE bwthumb_server_lib)
target_link_libraries(fuzz_head PRIVATE bwthumb_server_lib)

add_executable(make_fuzz_seeds ${CMAKE_CURRENT_SOURCE_DIR}/make_seeds.cpp)
target_link_libraries(make_fuzz_seeds PRIVATE bwthumb_test_support bwthumb_warnings
                                              nlohmann_json::nlohmann_json)
