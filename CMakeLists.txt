cmake_minimum_required(VERSION 3.25)
project(OrthoGuide VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(OG_WERROR "Treat warnings as errors (on in CI)" OFF)
option(OG_BUILD_TESTS "Build the tests" ON)
option(OG_BUILD_BENCH "Build the benchmarks" ON)
# Fuzzing (issue 9, docs/bad-input.md): clang only. Instruments everything built here with
# libFuzzer coverage + ASan + UBSan and adds one fuzz_<name> executable per parser (tests/fuzz/).
option(OG_FUZZ "Build the libFuzzer targets (clang only)" OFF)
if(OG_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "OG_FUZZ needs clang: configure with CC=clang CXX=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

# Sanitizers for the whole tree (our code, the tests, the statically built ImGui backends):
# OG_SANITIZE=address,undefined (ASan+UBSan, every UB report fatal) or thread (TSan). Presets in
# CMakePresets.json; commands and figures in docs/checks.md.
set(OG_SANITIZE "" CACHE STRING "Sanitizers: empty, address,undefined, or thread")
if(OG_SANITIZE)
  if(OG_SANITIZE MATCHES "thread" AND OG_SANITIZE MATCHES "address")
    message(FATAL_ERROR "OG_SANITIZE: thread cannot be combined with address")
  endif()
  add_compile_options(-fsanitize=${OG_SANITIZE} -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=${OG_SANITIZE})
  if(OG_SANITIZE MATCHES "undefined")
    add_compile_options(-fno-sanitize-recover=undefined)
  endif()
  if(OG_SANITIZE MATCHES "thread")
    # GCC 12 warns that TSan does not model std::atomic_thread_fence; not an error of ours.
    add_compile_options(-Wno-tsan)
  endif()
  message(STATUS "Sanitizers: ${OG_SANITIZE}")
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

# Warnings for our own targets only (third-party headers are included as SYSTEM).
add_library(og_warnings INTERFACE)
target_compile_options(og_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
  -Wno-sign-conversion $<$<BOOL:${OG_WERROR}>:-Werror>)

find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(GDCM REQUIRED)
find_package(meshoptimizer REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(embree 3 REQUIRED)
find_path(TINYGLTF_INCLUDE_DIR tiny_gltf.h PATHS /usr/include REQUIRED)
find_path(STB_INCLUDE_DIR stb_image.h PATH_SUFFIXES stb REQUIRED)

find_package(PkgConfig REQUIRED)
pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)
find_package(glfw3 3.3 REQUIRED)
find_package(glm REQUIRED)  # the renderer's GPU-side types and uniforms (engine/render/gl_types.h)
# Dear ImGui from Debian's libimgui-dev (the core as a static library); its GLFW and OpenGL3
# backends are compiled from the sources the package ships, with GL through libepoxy.
set(OG_IMGUI_BACKENDS /usr/share/doc/libimgui-dev/examples/backends)
add_library(og_imgui STATIC ${OG_IMGUI_BACKENDS}/imgui_impl_opengl3.cpp ${OG_IMGUI_BACKENDS}/imgui_impl_glfw.cpp)
target_include_directories(og_imgui SYSTEM PUBLIC /usr/include/imgui /usr/include/imgui/backends)
target_compile_definitions(og_imgui PUBLIC IMGUI_IMPL_OPENGL_LOADER_CUSTOM)
target_compile_options(og_imgui PRIVATE -include epoxy/gl.h -w)
pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui)
target_link_libraries(og_imgui PUBLIC PkgConfig::IMGUI PkgConfig::EPOXY glfw)

add_subdirectory(engine)
add_subdirectory(planning)
add_subdirectory(nhp)
add_subdirectory(navigation)
add_subdirectory(app)

if(OG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(OG_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(OG_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# og::read_dicom runs GDCM in orthoguide-reader (engine/isolated.h): every executable that can
# read DICOM is built after it.
foreach(og_reads_dicom orthoguide og_engine_tests og_app_tests og_planning_tests og_nhp_tests og_navigation_tests
        og_bench_dicom)
  if(TARGET ${og_reads_dicom})
    add_dependencies(${og_reads_dicom} orthoguide-reader)
  endif()
endforeach()
