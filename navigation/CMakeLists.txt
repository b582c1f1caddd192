# og_navigation: tracker samples and their lock-free ring, registration, the transform chain
# (thesis eq. 12-15), tracker protocols. Depends on engine; reads the plan only through
# planning's navigation-plan reader.
file(GLOB OG_NAV_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT OG_NAV_SOURCES)
  return()
endif()
add_library(og_navigation STATIC ${OG_NAV_SOURCES})
# OpenIGTLink (libopenigtlink-dev, config in /usr/lib/openigtlink): its headers are not warning-clean.
find_package(OpenIGTLink REQUIRED PATHS /usr/lib/openigtlink)
target_include_directories(og_navigation SYSTEM PRIVATE ${OpenIGTLink_INCLUDE_DIRS})
target_link_directories(og_navigation PUBLIC ${OpenIGTLink_LIBRARY_DIRS})
target_link_libraries(og_navigation PRIVATE ${OpenIGTLink_LIBRARIES})
target_include_directories(og_navigation PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(og_navigation PUBLIC og_engine og_planning Threads::Threads PRIVATE og_warnings nlohmann_json::nlohmann_json)
# libusb-1.0 for the USB-serial adapter listing and hotplug watcher (usb_devices.cpp).
find_package(PkgConfig REQUIRED)
pkg_check_modules(OG_LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
target_link_libraries(og_navigation PRIVATE PkgConfig::OG_LIBUSB)
