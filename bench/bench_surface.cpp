// Surface extraction on the sample CT at the bone threshold (226 HU), with 1 and 2 threads, and
// (when VTK is installed) vtkFlyingEdges3D on the same volume in the same run.
//
//   build/bench/og_bench_surface [--benchmark_repetitions=5 ...]
//
// Both sides run on the unpadded volume (the padded one closes the surface at the border, which
// VTK does not do) so the triangle counts can be compared; the counters print triangles per run.
// Each side runs two ways (`reuse`):
//   0  a fresh output per run: OrthoGuide's extract_isosurface, and a new vtkFlyingEdges3D per run;
//   1  the output reused: one og::IsoSurfaceExtractor and one og::Mesh, and one vtkFlyingEdges3D
//      with Modified() + Update() per run, as VTK's own pipelines re-execute a filter.
// The first pays for allocating and first-touching the output each run (about 1.6 ms per MB on
// this VM) when the allocator hands freed memory back to the system. glibc does that by default
// for large blocks, and vtkFlyingEdges3D re-allocates its output at every execution, so even a
// reused VTK filter pays the faults then. By default this benchmark keeps freed memory in the
// process (mallopt: no mmap for blocks under 32 MiB, no trimming), as a long-running program that
// has warmed up does, for both sides alike: each anchor at its best. `--default-malloc` leaves
// glibc's defaults. The counter `faults` is the minor page faults per run. A summary after the
// benchmarks prints both ways, and the ratio VTK / OrthoGuide of each side's best.
//
//   build/bench/og_bench_surface [--default-malloc]
#include <benchmark/benchmark.h>

#include <malloc.h>
#include <sys/resource.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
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

long minor_faults() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

bool g_keep_freed = true;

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
  const bool reuse = state.range(2) != 0;
  size_t tris = 0;
  og::IsoSurfaceExtractor extractor;
  og::Mesh kept;
  const long faults0 = minor_faults();
  for (auto _ : state) {
    if (reuse) {
      extractor.extract(v, opt, kept);
      tris = kept.triangle_count();
      benchmark::DoNotOptimize(kept.triangles.data());
    } else {
      og::Mesh m = og::extract_isosurface(v, opt);
      tris = m.triangle_count();
      benchmark::DoNotOptimize(m.triangles.data());
    }
  }
  state.counters["triangles"] = double(tris);
  state.counters["faults"] = benchmark::Counter(double(minor_faults() - faults0), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_OrthoGuide)->ArgNames({"threads", "normals", "reuse"})->ArgsProduct({{1, 2}, {1, 0}, {0, 1}})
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
  const bool reuse = state.range(2) != 0;
  auto configure = [&](vtkFlyingEdges3D* fe) {
    fe->SetInputData(img);
    fe->SetValue(0, og::kIsoBoneHU);
    fe->SetComputeNormals(state.range(1) != 0);
    fe->SetComputeGradients(false);
    fe->SetComputeScalars(false);
  };
  vtkNew<vtkFlyingEdges3D> kept;
  configure(kept);
  size_t tris = 0;
  const long faults0 = minor_faults();
  for (auto _ : state) {
    if (reuse) {
      kept->Modified();  // re-executes on the next Update(), into the same output
      kept->Update();
      tris = size_t(kept->GetOutput()->GetNumberOfPolys());
    } else {
      vtkNew<vtkFlyingEdges3D> fe;
      configure(fe);
      fe->Update();
      tris = size_t(fe->GetOutput()->GetNumberOfPolys());
    }
  }
  state.counters["triangles"] = double(tris);
  state.counters["faults"] = benchmark::Counter(double(minor_faults() - faults0), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_VtkFlyingEdges3D)->ArgNames({"threads", "normals", "reuse"})->ArgsProduct({{1, 2}, {1, 0}, {0, 1}})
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
    std::printf("\nsummary (sample %s, 226 HU, unpadded; fresh = a new output per run, reused = the output kept; allocator: %s):\n",
                og::sample_case_path().c_str(), g_keep_freed ? "freed memory kept (the default)" : "glibc default (--default-malloc)");
    auto get = [&](const std::string& n) { return mean_ms().count(n) ? mean_ms().at(n) : 0.0; };
    for (const char* cfg : {"threads:1/normals:1", "threads:2/normals:1", "threads:1/normals:0", "threads:2/normals:0"}) {
      const std::string og_name = std::string("BM_OrthoGuide/") + cfg, vtk_name = std::string("BM_VtkFlyingEdges3D/") + cfg;
      const double og_fresh = get(og_name + "/reuse:0"), og_reused = get(og_name + "/reuse:1");
      if (og_fresh <= 0 || og_reused <= 0) continue;
      const double og_best = std::min(og_fresh, og_reused);
      std::printf("  %-20s OrthoGuide fresh %6.2f, reused %6.2f ms, %zu triangles", cfg, og_fresh, og_reused,
                  size_t(tris_.at(og_name + "/reuse:1")));
      const double vtk_fresh = get(vtk_name + "/reuse:0"), vtk_reused = get(vtk_name + "/reuse:1");
      if (vtk_fresh > 0 && vtk_reused > 0) {
        const double vtk_best = std::min(vtk_fresh, vtk_reused);
        std::printf(" | VTK fresh %6.2f, reused %6.2f ms, %zu triangles | best/best VTK/OrthoGuide %.2fx (fresh/fresh %.2fx), "
                    "triangle count %+.3f%%",
                    vtk_fresh, vtk_reused, size_t(tris_.at(vtk_name + "/reuse:1")), vtk_best / og_best, vtk_fresh / og_fresh,
                    100.0 * (tris_.at(og_name + "/reuse:1") - tris_.at(vtk_name + "/reuse:1")) / tris_.at(vtk_name + "/reuse:1"));
      }
      std::printf("\n");
    }
  }

 private:
  std::map<std::string, double> tris_;
};

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i)
    if (std::strcmp(argv[i], "--default-malloc") == 0) {
      g_keep_freed = false;
      for (int k = i; k + 1 <= argc; ++k) argv[k] = argv[k + 1];
      --argc;
      break;
    }
  if (g_keep_freed) {
    mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);  // glibc's upper limit: blocks below it come from the heap
    mallopt(M_TRIM_THRESHOLD, 1 << 30);          // and the heap is never trimmed back to the system
  }
  SummaryReporter reporter;
  return og::bench::run_on_sample("og_bench_surface", argc, argv, reporter);
}
