# engine: volumes and their readers, iso-surfaces, meshes and mesh I/O, threads, progress.
# Knows nothing of surgery.
file(GLOB OG_ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(og_engine STATIC ${OG_ENGINE_SOURCES})
target_include_directories(og_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(og_engine SYSTEM PRIVATE ${GDCM_INCLUDE_DIRS} ${TINYGLTF_INCLUDE_DIR} ${STB_INCLUDE_DIR})
target_link_libraries(og_engine
  PUBLIC Eigen3::Eigen Threads::Threads nlohmann_json::nlohmann_json  # engine/transform_json.h is header templates
  PRIVATE og_warnings ZLIB::ZLIB gdcmMSFF meshoptimizer::meshoptimizer embree)

# og_render: the OpenGL renderer and the two platform backends (EGL headless, GLFW window).
# GL entry points through libepoxy, usable under both; what it hands GL is GLM (render/gl_types.h).
file(GLOB OG_RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/render/*.cpp)
add_library(og_render STATIC ${OG_RENDER_SOURCES})
target_link_libraries(og_render PUBLIC og_engine PRIVATE og_warnings PkgConfig::EPOXY glfw og_imgui glm::glm meshoptimizer::meshoptimizer)

# orthoguide-reader: the reader process (engine/isolated.h) that decodes DICOM with GDCM for
# og::read_dicom, started by posix_spawn. run_isolated finds it by $OG_READER_HELPER, beside the
# running executable, or at this build's path (compiled into og_engine). Every executable that
# reads DICOM depends on it (the top-level CMakeLists.txt).
add_executable(orthoguide-reader reader/main.cpp)
target_link_libraries(orthoguide-reader PRIVATE og_engine og_warnings)
target_compile_definitions(og_engine PRIVATE OG_READER_BUILD_PATH="$<TARGET_FILE:orthoguide-reader>")
