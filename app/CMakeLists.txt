# app: the orthoguide executable: CLI subcommands and the GUI. Owns no algorithm.
# og_app: the window's state, modes and panels (one file each), shared by the executable and the UI tests.
add_library(og_app STATIC session.cpp gui.cpp ui_theme.cpp ui_frame.cpp ui_panels.cpp ui_view3d.cpp ui_slices.cpp ui_move.cpp ui_plan.cpp plan_controller.cpp plan_files.cpp plan_segments.cpp plan_steps.cpp ui_nhp.cpp nhp_controller.cpp ui_nav.cpp ui_nav_overlay.cpp nav_controller.cpp nav_files.cpp background.cpp demo.cpp)
target_include_directories(og_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# Navigate mode's tool models (assets/tools/*.glb; $OG_TOOL_MODELS_DIR overrides at run time).
target_compile_definitions(og_app PRIVATE OG_ASSET_DIR="${PROJECT_SOURCE_DIR}/assets")
target_link_libraries(og_app PUBLIC og_render og_planning og_nhp og_navigation og_imgui PRIVATE og_warnings PkgConfig::EPOXY nlohmann_json::nlohmann_json)

# Each subcommand family lives in its own cli*.cpp.
file(GLOB OG_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli*.cpp)
add_executable(orthoguide main.cpp ${OG_CLI_SOURCES})
target_link_libraries(orthoguide PRIVATE og_app og_nhp og_navigation og_planning og_engine og_warnings nlohmann_json::nlohmann_json)
target_compile_definitions(orthoguide PRIVATE OG_VERSION="${PROJECT_VERSION}")
