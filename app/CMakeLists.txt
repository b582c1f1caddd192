# app: the orthoguide executable (CLI subcommands; the GUI lands with the renderer). Owns no algorithm.
file(GLOB OG_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(orthoguide ${OG_APP_SOURCES})
target_link_libraries(orthoguide PRIVATE og_engine og_warnings nlohmann_json::nlohmann_json)
target_compile_definitions(orthoguide PRIVATE OG_VERSION="${PROJECT_VERSION}")
