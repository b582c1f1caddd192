// What reading DICOM in the reader process costs (engine/isolated.h, docs/bad-input.md): read_dicom
// (GDCM in orthoguide-reader, started by posix_spawn; the voxels back through a memory file)
// against read_dicom_in_process on the same series, and the reader alone: posix_spawn, exec and
// GDCM's libraries loaded, listing an empty folder.
//
//   build/bench/og_bench_dicom [FOLDER] [--benchmark_repetitions=5 ...]
//   FOLDER: a DICOM series; default build/test-data/sample_dicom (the sample case written as 74
//   DICOM slices by tests/tools/make_test_data.py).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "engine/volume_io.h"

namespace {

std::string g_folder = OG_BENCH_DICOM_DEFAULT;

void BM_ReadDicomInProcess(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(og::read_dicom_in_process(g_folder).voxels.data());
}
BENCHMARK(BM_ReadDicomInProcess)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

void BM_ReadDicomIsolated(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(og::read_dicom(g_folder).voxels.data());
}
BENCHMARK(BM_ReadDicomIsolated)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

void BM_ReaderProcessAlone(benchmark::State& state) {
  const std::filesystem::path empty = std::filesystem::temp_directory_path() / "og_bench_dicom_empty";
  std::filesystem::create_directories(empty);
  for (auto _ : state) benchmark::DoNotOptimize(og::list_dicom_series(empty.string()).size());
  std::filesystem::remove(empty);
}
BENCHMARK(BM_ReaderProcessAlone)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (argc > 1) g_folder = argv[1];
  if (!std::filesystem::is_directory(g_folder)) {
    std::fprintf(stderr, "og_bench_dicom: no DICOM series at %s (build the tests: it is written with the test data)\n",
                 g_folder.c_str());
    return 1;
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
