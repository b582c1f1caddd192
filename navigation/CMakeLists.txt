# og_navigation: tracker samples and their lock-free ring, registration, the transform chain
# (thesis eq. 12-15), tracker protocols. Depends on engine; reads the plan only through
# planning's navigation-plan reader.
file(GLOB OG_NAV_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT OG_NAV_SOURCES)
  return()
endif()
add_library(og_navigation STATIC ${OG_NAV_SOURCES})
target_include_directories(og_navigation PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(og_navigation PUBLIC og_engine og_planning Threads::Threads PRIVATE og_warnings nlohmann_json::nlohmann_json)
