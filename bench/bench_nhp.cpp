// NHP per photograph on the sample: a simulated photograph through the thesis's camera (3216 x
// 2136 px, 10 ceramic markers of 4 mm, head at roll 4, pitch -6, yaw 5 deg), the CT with the
// markers burnt in. Times each stage and the whole solve (photo markers + matching + POSIT +
// refinement, the CT markers found once per case). On one core: OpenCV's own threads are set to 1
// (`--threads N` to give it N).
//   build/bench/og_bench_nhp [--threads N] [--benchmark_repetitions=3 --benchmark_report_aggregates_only=true]
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <opencv2/core/utility.hpp>

#include "bench_main.h"
#include "engine/paths.h"
#include "engine/volume.h"
#include "nhp/simulate.h"
#include "nhp/solve.h"

namespace {

using namespace og::nhp;

struct Fixture {
  og::Volume ct;
  SimulationOptions options;
  SimulationResult sim;
  std::vector<CtMarker> ct_markers;
  std::vector<PhotoMarker> photo_markers;
};

const Fixture& fixture() {
  static const std::unique_ptr<Fixture> f = [] {
    auto x = std::make_unique<Fixture>();
    const og::Volume scan = og::read_volume(og::sample_case_path());
    x->options.markers.count = 10;
    x->options.markers.diameter_mm = 4.0;
    x->options.markers.seed = 7;
    x->options.pose = {4.0, -6.0, 5.0};
    x->sim = simulate_photo(scan, x->options);
    x->ct = scan;
    burn_markers(x->ct, x->sim.markers_ct_mm, x->options.markers.diameter_mm);
    x->ct_markers = detect_ct_markers(x->ct);
    x->photo_markers = detect_photo_markers(x->sim.photo);
    const NhpSolution s = solve_nhp(x->photo_markers, x->ct_markers, x->options.camera);
    std::printf("bench_nhp: %d x %d px, %zu photo markers, %zu CT markers, %zu pairs; roll %+.3f pitch %+.3f yaw %+.3f deg "
                "(truth %+.1f %+.1f %+.1f), %.2f px RMS\n",
                x->sim.photo.width, x->sim.photo.height, x->photo_markers.size(), x->ct_markers.size(),
                s.correspondence.pairs.size(), s.angles.roll_deg, s.angles.pitch_deg, s.angles.yaw_deg, x->options.pose.roll_deg,
                x->options.pose.pitch_deg, x->options.pose.yaw_deg, s.refined.rms_px);
    return x;
  }();
  return *f;
}

void BM_DetectPhotoMarkers(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) benchmark::DoNotOptimize(detect_photo_markers(f.sim.photo));
}
BENCHMARK(BM_DetectPhotoMarkers)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_DetectCtMarkers(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) benchmark::DoNotOptimize(detect_ct_markers(f.ct));
}
BENCHMARK(BM_DetectCtMarkers)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_MatchMarkers(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) benchmark::DoNotOptimize(match_markers(f.ct_markers, f.photo_markers, f.options.camera));
}
BENCHMARK(BM_MatchMarkers)->Unit(benchmark::kMillisecond)->UseRealTime();

// What a photograph costs once the case's CT markers are known: detect, match, POSIT, refine.
void BM_SolvePhotograph(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) benchmark::DoNotOptimize(solve_nhp(detect_photo_markers(f.sim.photo), f.ct_markers, f.options.camera));
}
BENCHMARK(BM_SolvePhotograph)->Unit(benchmark::kMillisecond)->UseRealTime();

struct Reporter : benchmark::ConsoleReporter {
  void Summary() const {}
};

}  // namespace

int main(int argc, char** argv) {
  int threads = 1;
  for (int i = 1; i + 1 < argc; ++i)
    if (std::strcmp(argv[i], "--threads") == 0) {
      threads = std::atoi(argv[i + 1]);
      if (threads < 1) {
        std::fprintf(stderr, "og_bench_nhp: --threads needs a positive number, got '%s'\n", argv[i + 1]);
        return 1;
      }
      for (int k = i; k + 2 <= argc; ++k) argv[k] = argv[k + 2];
      argc -= 2;
      break;
    }
  cv::setNumThreads(threads);
  std::printf("og_bench_nhp: OpenCV threads %d\n", cv::getNumThreads());
  Reporter reporter;
  return og::bench::run_on_sample("og_bench_nhp", argc, argv, reporter);
}
