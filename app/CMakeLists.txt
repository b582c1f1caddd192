# app: the orthoguide executable: CLI subcommands. Owns no algorithm.
add_executable(orthoguide main.cpp cli.cpp)
target_link_libraries(orthoguide PRIVATE og_engine og_warnings nlohmann_json::nlohmann_json)
target_compile_definitions(orthoguide PRIVATE OG_VERSION="${PROJECT_VERSION}")
