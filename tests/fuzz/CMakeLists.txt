# libFuzzer harnesses, one executable per parser: fuzz_<name> from fuzz_<name>.cpp.
# Only with -DOG_FUZZ=ON (clang); run them with tools/fuzz.sh (docs/bad-input.md).
file(GLOB OG_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
foreach(og_fuzz_src ${OG_FUZZ_SOURCES})
  get_filename_component(og_fuzz_name ${og_fuzz_src} NAME_WE)
  add_executable(${og_fuzz_name} ${og_fuzz_src})
  target_compile_options(${og_fuzz_name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${og_fuzz_name} PRIVATE -fsanitize=fuzzer)
  target_compile_options(${og_fuzz_name} PRIVATE -Werror)
  target_link_libraries(${og_fuzz_name} PRIVATE og_engine og_planning
    $<TARGET_NAME_IF_EXISTS:og_navigation> $<TARGET_NAME_IF_EXISTS:og_nhp> og_warnings nlohmann_json::nlohmann_json)
  add_dependencies(${og_fuzz_name} orthoguide-reader)  # og::read_dicom runs it (engine/isolated.h)
  list(APPEND OG_FUZZ_TARGETS ${og_fuzz_name})
endforeach()
add_custom_target(og_fuzz DEPENDS ${OG_FUZZ_TARGETS})
# The OpenIGTLink harness fixes CRC-64s with the library's crc64 (its headers are not warning-clean).
if(TARGET fuzz_igtl)
  find_package(OpenIGTLink REQUIRED PATHS /usr/lib/openigtlink)
  target_include_directories(fuzz_igtl SYSTEM PRIVATE ${OpenIGTLink_INCLUDE_DIRS})
  target_link_directories(fuzz_igtl PRIVATE ${OpenIGTLink_LIBRARY_DIRS})
  target_link_libraries(fuzz_igtl PRIVATE ${OpenIGTLink_LIBRARIES})
endif()
