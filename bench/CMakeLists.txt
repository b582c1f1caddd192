find_package(benchmark REQUIRED)
find_package(VTK 9 QUIET COMPONENTS FiltersCore CommonCore CommonDataModel)

add_executable(og_bench_surface bench_surface.cpp)
target_link_libraries(og_bench_surface PRIVATE og_engine og_warnings benchmark::benchmark)
if(VTK_FOUND)
  message(STATUS "VTK ${VTK_VERSION} found: the surface benchmark compares against vtkFlyingEdges3D")
  target_link_libraries(og_bench_surface PRIVATE ${VTK_LIBRARIES})
  target_compile_definitions(og_bench_surface PRIVATE OG_HAVE_VTK=1)
  # VTK 9.1's vtkSMPTools.h does not compile as C++20 (template-id constructors).
  set_target_properties(og_bench_surface PROPERTIES CXX_STANDARD 17)
endif()

# Ray picking on the sample skull: og::Picker against raw Embree on the same mesh and rays.
add_executable(og_bench_pick bench_pick.cpp)
target_link_libraries(og_bench_pick PRIVATE og_engine og_warnings benchmark::benchmark embree)

# Frame time of the renderer and of a whole UI frame (headless EGL; llvmpipe without a GPU).
add_executable(og_bench_frame bench_frame.cpp)
target_link_libraries(og_bench_frame PRIVATE og_app og_engine og_warnings benchmark::benchmark PkgConfig::EPOXY)

# Virtual osteotomy on the sample: bone mask + bounded plane cut + split + two segment surfaces, at
# CT resolution and at 0.5 mm isotropic.
add_executable(og_bench_osteotomy bench_osteotomy.cpp)
target_link_libraries(og_bench_osteotomy PRIVATE og_planning og_engine benchmark::benchmark og_warnings)
