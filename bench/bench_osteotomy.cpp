// Virtual osteotomy on the sample CT: bone mask (226..3071 HU) + one bounded Le Fort I plane cut +
// split into segments + watertight surfaces of the two largest segments, at CT resolution
// (0.957 x 0.957 x 1.5 mm, 256 x 256 x 108) and on a 0.5 mm isotropic grid (489 x 489 x 322).
//
//   build/bench/og_bench_osteotomy [--benchmark_repetitions=3 ...]
//
// Each iteration runs the whole chain; the counters give each stage's mean time (ms), the grid
// size, the segment count and the triangles of the two surfaces.
//
// Every iteration allocates its label grid, binary volumes and meshes afresh, so first-touch page
// faults are part of the figure (on a virtual machine they can dominate the 0.5 mm case). To see
// the compute alone, let malloc keep and reuse the memory:
//   GLIBC_TUNABLES=glibc.malloc.trim_threshold=4000000000:glibc.malloc.mmap_threshold=4000000000
//   build/bench/og_bench_osteotomy   (the two lines as one command)
#include <benchmark/benchmark.h>

#include <array>
#include <chrono>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "engine/paths.h"
#include "engine/volume_io.h"
#include "planning/osteotomy.h"

namespace {

// The sample CT, read once; null when it is missing.
const og::Volume* sample() {
  static const std::unique_ptr<const og::Volume> v = []() -> std::unique_ptr<const og::Volume> {
    const std::string path = og::sample_case_path();
    if (!std::filesystem::exists(path)) return nullptr;
    return std::make_unique<const og::Volume>(og::read_inv3(path));
  }();
  return v.get();
}

// The Le Fort I plane of the osteotomy test: axial, 26.6 mm above slice 0 (the occlusal plane),
// bounded by a polygon around the maxilla given as CT (column, row) corners.
og::plan::PlaneCut le_fort_plane(const og::Volume& ct) {
  static const std::array<std::array<double, 2>, 8> corners_ij = {
      {{92, 138}, {170, 138}, {172, 168}, {186, 176}, {186, 245}, {76, 245}, {76, 176}, {90, 168}}};
  og::plan::PlaneCut cut;
  cut.point_mm = ct.position_mm(131, 192, 0) + Eigen::Vector3d(0, 0, 26.6);
  cut.normal = {0, 0, 1};
  cut.kerf_mm = 1.0;
  for (const auto& c : corners_ij) cut.polygon_mm.push_back(ct.position_mm(c[0], c[1], 0));
  return cut;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// range(0): label grid spacing in tenths of a mm (0 = the CT grid); range(1): threads (0 = all).
void BM_Osteotomy(benchmark::State& state) {
  const og::Volume* ct = sample();
  if (!ct) {
    state.SkipWithError("sample case missing: run tools/fetch-sample.sh");
    return;
  }
  const double iso_mm = double(state.range(0)) / 10.0;
  const int threads = int(state.range(1));
  const og::plan::PlaneCut cut = le_fort_plane(*ct);
  std::array<double, 4> stage_ms{};
  size_t segments = 0, triangles = 0, voxels = 0;
  for (auto _ : state) {
    auto t = std::chrono::steady_clock::now();
    og::plan::LabelVolume labels = og::plan::bone_mask(*ct, 226.0f, 3071.0f, iso_mm, threads);
    stage_ms[0] += ms_since(t);
    t = std::chrono::steady_clock::now();
    og::plan::apply_cut(labels, cut, threads);
    stage_ms[1] += ms_since(t);
    t = std::chrono::steady_clock::now();
    const og::plan::SplitReport rep = og::plan::split(labels, 100.0, og::plan::FragmentPolicy::MergeIntoLargestNeighbour, 2.0, threads);
    stage_ms[2] += ms_since(t);
    t = std::chrono::steady_clock::now();
    triangles = 0;
    for (uint16_t l = 1; l <= 2 && l <= rep.segments.size(); ++l) {
      og::Mesh m = og::plan::segment_surface(labels, l, threads);
      triangles += m.triangle_count();
      benchmark::DoNotOptimize(m.triangles.data());
    }
    stage_ms[3] += ms_since(t);
    segments = rep.segments.size();
    voxels = labels.voxel_count();
  }
  const double n = double(state.iterations());
  state.counters["mask_ms"] = stage_ms[0] / n;
  state.counters["cut_ms"] = stage_ms[1] / n;
  state.counters["split_ms"] = stage_ms[2] / n;
  state.counters["surf2_ms"] = stage_ms[3] / n;
  state.counters["Mvoxels"] = double(voxels) / 1e6;
  state.counters["segments"] = double(segments);
  state.counters["triangles"] = double(triangles);
}
BENCHMARK(BM_Osteotomy)->ArgNames({"iso_dmm", "threads"})->Args({0, 0})->Args({5, 0})->Args({0, 1})->Args({5, 1})
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
