# og_navigation: tracker samples and their lock-free ring, registration, the transform chain
# (thesis eq. 12-15), tracker protocols. Depends on engine; reads the plan only through
# planning's navigation-plan reader.
file(GLOB OG_NAV_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT OG_NAV_SOURCES)
  return()
endif()
# One function configures the library and, with OG_NAV_TSAN, a ThreadSanitizer build of the same
# sources (og_navigation_tsan) inside the ordinary build: CI checks the threaded navigation code
# under TSan without rebuilding engine and planning (they are not instrumented: races inside them
# would go unseen; the tracker threads, the ring and the sources are all navigation code).
find_package(OpenIGTLink REQUIRED PATHS /usr/lib/openigtlink)
find_package(PkgConfig REQUIRED)
pkg_check_modules(OG_LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
function(og_navigation_library name)
  add_library(${name} STATIC ${OG_NAV_SOURCES})
  # OpenIGTLink (libopenigtlink-dev, config in /usr/lib/openigtlink): its headers are not warning-clean.
  target_include_directories(${name} SYSTEM PRIVATE ${OpenIGTLink_INCLUDE_DIRS})
  target_link_directories(${name} PUBLIC ${OpenIGTLink_LIBRARY_DIRS})
  target_link_libraries(${name} PRIVATE ${OpenIGTLink_LIBRARIES})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(${name} PUBLIC og_engine og_planning Threads::Threads PRIVATE og_warnings nlohmann_json::nlohmann_json)
  # libusb-1.0 for the USB-serial adapter listing and hotplug watcher (usb_devices.cpp).
  target_link_libraries(${name} PRIVATE PkgConfig::OG_LIBUSB)
endfunction()
og_navigation_library(og_navigation)
option(OG_NAV_TSAN "Also build og_navigation_tsan and og_navigation_tsan_tests (ThreadSanitizer)" OFF)
if(OG_NAV_TSAN)
  og_navigation_library(og_navigation_tsan)
  target_compile_options(og_navigation_tsan PRIVATE -fsanitize=thread -fno-omit-frame-pointer -g -Wno-tsan)
  target_link_options(og_navigation_tsan INTERFACE -fsanitize=thread)
endif()
