# og_nhp: natural head position from one photograph: camera model (eq. 11), markers in the photo
# and in the CT, correspondence, POSIT (eq. 6-10) and refinement, the NHP frame, simulation and
# the phantom evaluation with its statistics. Depends on engine only (planning reads its frame
# through og::plan::AnatomicalFrame, filled by the app).
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d imgcodecs)
pkg_check_modules(EXIF REQUIRED IMPORTED_TARGET libexif)
file(GLOB OG_NHP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT OG_NHP_SOURCES)
  return()
endif()
add_library(og_nhp STATIC ${OG_NHP_SOURCES})
target_include_directories(og_nhp PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(og_nhp SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(og_nhp PUBLIC og_engine PRIVATE og_render og_warnings ${OpenCV_LIBS} PkgConfig::EXIF nlohmann_json::nlohmann_json)
