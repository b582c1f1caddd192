// End-to-end guidance latency: simulated Polaris -> NdiClient (TCP, or the pty with --pty) ->
// consumer thread -> the guidance session (ingest, then evaluate on every new maxilla sample: the
// code Navigate mode and `orthoguide guide` run).
// Latency per frame = host time after evaluate - host time the simulator finished writing that
// frame's BX reply (its reply observer). Default: 400 Hz nominal, 10 minutes of device time =
// 240000 frames, polled as fast as the simulator answers (device_time = frame / 400).
// --rate HZ runs the simulated camera at HZ instead (BX replies repeat a frame until the next one;
// the client pushes each frame once): the hand-over latency without queueing in the ring.
// --soak: the soak of issue 9 (10 minutes simulated at 400 Hz, compressed: 240000 frames polled as
// fast as the simulator answers, unless --frames / --rate say otherwise) with the resident set
// (/proc/self/statm) at the start, after a warm-up of 1 minute simulated (24000 frames) and at
// the end; exit status 1 also when it grew by more than 1 MiB after the warm-up.
//   build/bench/og_bench_guide [--frames N] [--pty] [--rate HZ] [--soak]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>

#include "guide_pipeline.h"

int main(int argc, char** argv) {
  og::bench::GuideRunOptions options;
  bool soak = false;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--pty") == 0) {
      options.pty = true;
    } else if (std::strcmp(argv[i], "--soak") == 0) {
      soak = true;
    } else if (std::strcmp(argv[i], "--rate") == 0 && i + 1 < argc) {
      options.camera_rate_hz = std::strtod(argv[++i], nullptr);
    } else if (std::strcmp(argv[i], "--frames") == 0 && i + 1 < argc) {
      options.frames = std::strtoull(argv[++i], nullptr, 10);
    } else {
      std::fprintf(stderr, "usage: og_bench_guide [--frames N] [--pty] [--rate HZ] [--soak]\n");
      return 2;
    }
  }
  if (options.frames == 0) return 2;
  if (soak) options.warmup_frames = std::min<std::uint64_t>(24'000, options.frames / 2);
  std::printf("og_bench_guide: %llu frames (%.1f s of device time at %.0f Hz), %s, camera %s, %u hardware threads\n",
              static_cast<unsigned long long>(options.frames), static_cast<double>(options.frames) / options.nominal_rate_hz,
              options.nominal_rate_hz, options.pty ? "pty" : "TCP",
              options.camera_rate_hz > 0 ? "paced" : "saturated (a frame per reply)", std::thread::hardware_concurrency());
  const og::bench::GuideRunResult r = og::bench::run_guide(options);
  const double fps = r.wall_s > 0 ? static_cast<double>(r.evaluations) / r.wall_s : 0.0;
  std::printf("%-34s %12.0f frames/s   latency p50 %9.1f us  p99 %10.1f us  max %11.1f us\n",
              options.pty ? "sim -> pty -> chain" : "sim -> TCP -> chain", fps, og::bench::quantile(r.latency_ns, 0.5) * 1e-3,
              og::bench::quantile(r.latency_ns, 0.99) * 1e-3, og::bench::quantile(r.latency_ns, 1.0) * 1e-3);
  std::printf("%-34s frames %llu  evaluated %llu  dropped samples %llu  frame gaps %llu  invalid readings %llu  "
              "reply errors %llu  wall %.1f s\n",
              "", static_cast<unsigned long long>(r.client.frames), static_cast<unsigned long long>(r.evaluations),
              static_cast<unsigned long long>(r.client.dropped), static_cast<unsigned long long>(r.out_of_order + r.head_out_of_order),
              static_cast<unsigned long long>(r.invalid_readings),
              static_cast<unsigned long long>(r.client.crc_errors + r.client.timeouts + r.client.other_errors), r.wall_s);
  if (r.invalid_readings > 0) std::printf("first invalid reading: %s\n", r.first_invalid_reason.c_str());
  bool memory_ok = true;
  if (soak) {
    const long long growth = static_cast<long long>(r.rss_end_kib - r.rss_warm_kib);
    memory_ok = growth <= 1024;
    std::printf("soak RSS: start %lld KiB, after warm-up (%llu frames) %lld KiB, end %lld KiB: growth after warm-up %lld KiB (%s)\n",
                static_cast<long long>(r.rss_start_kib), static_cast<unsigned long long>(options.warmup_frames),
                static_cast<long long>(r.rss_warm_kib), static_cast<long long>(r.rss_end_kib), growth,
                memory_ok ? "within 1 MiB" : "OVER 1 MiB");
  }
  return r.client.dropped == 0 && r.last_frame >= options.frames && memory_ok ? 0 : 1;
}
