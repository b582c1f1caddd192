# planning: landmarks, osteotomy, segments, relocation, plan operations (see docs/architecture.md).
file(GLOB OG_PLANNING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(og_planning STATIC ${OG_PLANNING_SOURCES})
target_include_directories(og_planning PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(og_planning
  PUBLIC og_engine
  PRIVATE og_warnings nlohmann_json::nlohmann_json)
