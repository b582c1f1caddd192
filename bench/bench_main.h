#pragma once
// The shared main() of the sample-case benchmarks: checks the sample is there, runs the
// benchmarks through `reporter`, then prints the reporter's summary.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <filesystem>

#include "engine/paths.h"

namespace og::bench {

template <typename Reporter>
int run_on_sample(const char* program, int argc, char** argv, Reporter& reporter) {
  if (!std::filesystem::exists(og::sample_case_path())) {
    std::fprintf(stderr, "%s: sample case missing at %s (run tools/fetch-sample.sh)\n", program,
                 og::sample_case_path().c_str());
    return 1;
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  reporter.Summary();
  benchmark::Shutdown();
  return 0;
}

}  // namespace og::bench
