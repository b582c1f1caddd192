// Surface extraction on the sample CT at the bone threshold (226 HU), with 1 and 2 threads, and
// (when VTK is installed) vtkFlyingEdges3D on the same volume in the same run.
//
//   build/bench/og_bench_surface [--benchmark_repetitions=5 ...]
//
// Both sides run on the unpadded volume (the padded one closes the surface at the border, which
// VTK does not do) so the triangle counts can be compared; the counters print triangles per run.
// A summary after the benchmarks prints the ratios VTK / OrthoGuide for the same configuration.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <string>

#include "bench_main.h"
#include "engine/isosurface.h"
#include "engine/paths.h"
#include "engine/volume_io.h"

#ifdef OG_HAVE_VTK
#include <vtkFlyingEdges3D.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPolyData.h>
#include <vtkSMPTools.h>
#include <vtkShortArray.h>
#include <vtkPointData.h>
#endif

namespace {

const og::Volume& sample() {
  static const og::Volume v = og::read_inv3(og::sample_case_path());
  return v;
}

std::map<std::string, double>& mean_ms() {
  static std::map<std::string, double> m;
  return m;
}

void BM_OrthoGuide(benchmark::State& state) {
  const og::Volume& v = sample();
  og::IsoSurfaceOptions opt;
  opt.iso = og::kIsoBoneHU;
  opt.pad_border = false;
  opt.threads = int(state.range(0));
  opt.compute_normals = state.range(1) != 0;
  size_t tris = 0;
  for (auto _ : state) {
    og::Mesh m = og::extract_isosurface(v, opt);
    tris = m.triangle_count();
    benchmark::DoNotOptimize(m.triangles.data());
  }
  state.counters["triangles"] = double(tris);
}
BENCHMARK(BM_OrthoGuide)->ArgNames({"threads", "normals"})->Args({1, 1})->Args({2, 1})->Args({1, 0})->Args({2, 0})
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);

#ifdef OG_HAVE_VTK
vtkImageData* vtk_sample() {
  static vtkImageData* img = [] {
    const og::Volume& v = sample();
    auto* im = vtkImageData::New();
    im->SetDimensions(v.dims[0], v.dims[1], v.dims[2]);
    im->SetSpacing(v.spacing_mm.x(), v.spacing_mm.y(), v.spacing_mm.z());
    vtkNew<vtkShortArray> a;
    a->SetNumberOfValues(vtkIdType(v.voxel_count()));
    std::copy(v.voxels.begin(), v.voxels.end(), a->GetPointer(0));
    a->SetName("HU");
    im->GetPointData()->SetScalars(a);
    return im;
  }();
  return img;
}

void BM_VtkFlyingEdges3D(benchmark::State& state) {
  vtkSMPTools::Initialize(int(state.range(0)));
  vtkImageData* img = vtk_sample();
  size_t tris = 0;
  for (auto _ : state) {
    vtkNew<vtkFlyingEdges3D> fe;
    fe->SetInputData(img);
    fe->SetValue(0, og::kIsoBoneHU);
    fe->SetComputeNormals(state.range(1) != 0);
    fe->SetComputeGradients(false);
    fe->SetComputeScalars(false);
    fe->Update();
    tris = size_t(fe->GetOutput()->GetNumberOfPolys());
  }
  state.counters["triangles"] = double(tris);
}
BENCHMARK(BM_VtkFlyingEdges3D)->ArgNames({"threads", "normals"})->Args({1, 1})->Args({2, 1})->Args({1, 0})->Args({2, 0})
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);
#endif

// Collects mean real time per run for the summary.
class SummaryReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& r : runs) {
      if (r.run_type != Run::RT_Iteration && r.aggregate_name != "mean") continue;
      // "BM_X/threads:1/normals:1/min_time:1.000/real_time[_mean]" -> "BM_X/threads:1/normals:1"
      std::string name = r.benchmark_name();
      for (const char* cut : {"/min_time", "/real_time", "_mean"})
        if (auto p = name.find(cut); p != std::string::npos) name = name.substr(0, p);
      mean_ms()[name] = r.GetAdjustedRealTime();
      tris_[name] = r.counters.count("triangles") ? double(r.counters.at("triangles")) : 0;
    }
  }
  void Summary() const {
    std::printf("\nsummary (sample %s, 226 HU, unpadded):\n", og::sample_case_path().c_str());
    for (const char* cfg : {"threads:1/normals:1", "threads:2/normals:1", "threads:1/normals:0", "threads:2/normals:0"}) {
      const std::string og_name = std::string("BM_OrthoGuide/") + cfg, vtk_name = std::string("BM_VtkFlyingEdges3D/") + cfg;
      if (!mean_ms().count(og_name)) continue;
      std::printf("  %-22s OrthoGuide %7.2f ms, %zu triangles", cfg, mean_ms()[og_name], size_t(tris_.at(og_name)));
      if (mean_ms().count(vtk_name))
        std::printf(" | VTK %7.2f ms, %zu triangles | VTK/OrthoGuide %.2fx, triangle count %+.3f%%", mean_ms()[vtk_name],
                    size_t(tris_.at(vtk_name)), mean_ms()[vtk_name] / mean_ms()[og_name],
                    100.0 * (tris_.at(og_name) - tris_.at(vtk_name)) / tris_.at(vtk_name));
      std::printf("\n");
    }
  }

 private:
  std::map<std::string, double> tris_;
};

}  // namespace

int main(int argc, char** argv) {
  SummaryReporter reporter;
  return og::bench::run_on_sample("og_bench_surface", argc, argv, reporter);
}
