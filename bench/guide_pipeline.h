#pragma once
// The end-to-end guidance pipeline shared by og_bench_guide and its unit test
// (tests/navigation/test_ndi_device.cpp, NdiGuide.*): a simulated Polaris (head + maxilla tools,
// the maxilla gliding towards a planned move) -> NdiClient over TCP (or the pty) -> a consumer
// thread handing each sample to the guidance session (GuidanceSession::ingest, as Navigate mode
// and `orthoguide guide` do) -> GuidanceSession::evaluate on every new maxilla sample. Latency = host time after evaluate - host time the simulator finished writing the BX
// reply of that frame (its reply observer), both host_now_ns().
#include <Eigen/Geometry>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "navigation/guidance_session.h"
#include "navigation/ndi_device.h"
#include "navigation/ndi_simulator.h"
#include "navigation/ring_buffer.h"
#include "navigation/sim_motion.h"
#include "navigation/transform_chain.h"
#include "planning/navigation_plan.h"

namespace og::bench {

/// How one pipeline run is set up.
struct GuideRunOptions {
  std::uint64_t frames = 240'000;    ///< maxilla frames to evaluate (device frames 1..frames)
  bool pty = false;                  ///< the pty (SerialPort) instead of TCP
  double nominal_rate_hz = 400.0;    ///< device_time_s = frame / this
  /// 0: a new device frame per BX reply (polled as fast as the simulator answers, saturated).
  /// > 0: the simulator's camera runs at this rate (NdiSimulatorConfig::frame_rate_hz); the client
  /// still polls as fast as it can and pushes each new frame once (paced: no queueing).
  double camera_rate_hz = 0.0;
  /// Soak: the resident set is read after this many maxilla frames (the warm-up) and at the last
  /// one (0: only at the start and the end).
  std::uint64_t warmup_frames = 0;
  /// Compressed time: how long the client waits for ring space before polling anyway (and
  /// dropping). Unit tests on a loaded machine raise it: they check delivery, not timing.
  int full_ring_wait_ms = 50;
  /// The chain's staleness limit (a sample older than this gives an invalid reading).
  std::int64_t max_age_ns = 100'000'000;
};

/// What one run measured.
struct GuideRunResult {
  std::uint64_t evaluations = 0;        ///< maxilla samples evaluated
  std::uint64_t valid_readings = 0;     ///< evaluations with a reading
  std::uint64_t invalid_readings = 0;   ///< evaluations without one
  std::string first_invalid_reason;     ///< the reason of the first invalid one
  std::uint64_t out_of_order = 0;       ///< maxilla samples whose frame was not previous + 1
  std::uint64_t head_out_of_order = 0;  ///< the same for the head tool
  std::uint64_t last_frame = 0;         ///< the last maxilla frame evaluated
  og::nav::SourceStats client;          ///< the client's counters at the end (dropped = ring drops)
  std::vector<std::int64_t> latency_ns; ///< per evaluated frame, in frame order
  double wall_s = 0.0;                  ///< from the client's start to the last evaluation
  double max_discrepancy_mm = 0.0;      ///< largest point discrepancy seen (a sanity figure)
  std::int64_t rss_start_kib = 0;       ///< resident set before anything was set up
  std::int64_t rss_warm_kib = 0;        ///< after warmup_frames evaluations (0 when warmup_frames is 0)
  std::int64_t rss_end_kib = 0;         ///< at the last evaluation, before the latency figures are gathered
};

/// This process's resident set in KiB (/proc/self/statm, second field); -1 if unreadable.
inline std::int64_t rss_kib() {
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (!f) return -1;
  long long size_pages = 0, resident_pages = 0;
  const int n = std::fscanf(f, "%lld %lld", &size_pages, &resident_pages);
  std::fclose(f);
  if (n != 2) return -1;
  return static_cast<std::int64_t>(resident_pages) * (static_cast<std::int64_t>(sysconf(_SC_PAGESIZE)) / 1024);
}

/// The two simulated tools: a head marker that sways and a maxilla marker riding on it that glides
/// 5 mm / 3 degrees over the first half of the run.
inline og::nav::NdiSimulatorConfig guide_simulator(std::uint64_t frames, double camera_rate_hz = 0.0) {
  using namespace og::nav;
  NdiSimulatorConfig c;
  SimTool head;
  head.handle = 0x0A;
  head.center_mm = {30, 10, -1400};
  head.amplitude_mm = 8;
  head.period_frames = 4000;
  SimTool maxilla = head;
  maxilla.handle = 0x0B;
  maxilla.center_mm = {60, -40, -1380};
  maxilla.move = true;
  maxilla.move_start_frame = 1;
  maxilla.move_frames = std::max<std::uint64_t>(1, frames / 2);
  maxilla.T_tracker_target = Eigen::Translation3d(65, -37, -1381) *
                             Eigen::AngleAxisd(3.0 * 3.14159265358979 / 180.0, Eigen::Vector3d(0.3, 1, 0.2).normalized());
  c.tools = {head, maxilla};
  c.noise_rms_mm = 0.25;
  c.seed = 7;
  c.frame_rate_hz = camera_rate_hz;  // 0: one device frame per BX reply
  return c;
}

/// A navigation plan with one "maxilla" segment, a planned move and 6 points of interest.
inline og::plan::NavigationPlan guide_plan() {
  og::plan::NavigationPlan plan;
  plan.frame = og::plan::ct_anatomical_frame();
  og::plan::NavigationSegment maxilla;
  maxilla.name = "maxilla";
  maxilla.T_plan_init = Eigen::Translation3d(0.5, 4.0, 2.0) * Eigen::AngleAxisd(0.05, Eigen::Vector3d(1, 0, 0));
  plan.segments = {maxilla};
  const Eigen::Vector3d pts[6] = {{-25, -70, -30}, {25, -70, -30}, {0, -85, -25}, {-30, -50, -35}, {30, -50, -35}, {0, -75, -10}};
  const char* names[6] = {"U1L", "U1R", "ANS", "U6L", "U6R", "A"};
  for (int i = 0; i < 6; ++i) {
    og::plan::PointOfInterest p;
    p.name = names[i];
    p.segment = "maxilla";
    p.initial_ct_mm = pts[i];
    p.planned_ct_mm = maxilla.T_plan_init * pts[i];
    plan.points.push_back(p);
  }
  return plan;
}

/// Runs the pipeline for `options.frames` maxilla frames.
inline GuideRunResult run_guide(const GuideRunOptions& options) {
  using namespace og::nav;
  const std::int64_t rss_start = rss_kib();
  const NdiSimulatorConfig sim_cfg = guide_simulator(options.frames, options.camera_rate_hz);
  // Calibration from noise-free sim poses at frame 0 (registration = start of tracking here).
  const Eigen::Isometry3d T_ct_tracker =
      Eigen::Translation3d(10, -150, 1300) * Eigen::AngleAxisd(0.3, Eigen::Vector3d(0, 0, 1)) * Eigen::Isometry3d::Identity();
  const Eigen::Isometry3d head0 = sim_pose(sim_cfg.tools[0], 0), max0 = sim_pose(sim_cfg.tools[1], 0);
  const ChainCalibration calibration = calibrate_chain(T_ct_tracker, max0, head0, head0, max0);
  GuidanceOptions guidance_options;
  guidance_options.max_age_ns = options.max_age_ns;
  GuidanceSession session(guidance_options);
  session.set_role(Role::Head, "head");
  session.set_role(Role::Maxilla, "maxilla");
  session.set_plan(guide_plan());
  session.set_calibration(calibration);

  auto sim = options.pty ? NdiSimulator::open_pty(sim_cfg) : NdiSimulator::listen_tcp(sim_cfg);
  const std::size_t slots = static_cast<std::size_t>(options.frames) + 1;
  std::unique_ptr<std::atomic<std::int64_t>[]> written_ns(new std::atomic<std::int64_t>[slots]);
  for (std::size_t i = 0; i < slots; ++i) written_ns[i].store(0, std::memory_order_relaxed);
  sim->set_reply_observer([&written_ns, slots](std::uint32_t frame, std::int64_t ns) {
    std::int64_t first = 0;  // a repeated frame (camera_rate_hz > 0) keeps its first write time
    if (frame < slots) written_ns[frame].compare_exchange_strong(first, ns, std::memory_order_acq_rel);
  });

  NdiClientConfig cc;
  cc.tool_names = {"head", "maxilla"};
  cc.nominal_frame_rate_hz = options.nominal_rate_hz;
  cc.reply_timeout_ms = 500;
  // Compressed time (camera_rate_hz == 0): the simulator answers ~50x faster than a 400 Hz camera,
  // so the client waits for ring space as a real camera, never ahead of a consumer that keeps
  // up with 20 kHz, would not need to. At a real camera rate the client never waits.
  cc.full_ring_wait_ms = options.camera_rate_hz > 0 ? 0 : options.full_ring_wait_ms;
  cc.break_reply_timeout_ms = 20;
  NdiClient::Opener opener;
  if (options.pty) {
    const std::string path = sim->slave_path();
    opener = [path] { return std::make_unique<SerialPort>(path); };
  } else {
    const std::uint16_t port = sim->tcp_port();
    opener = [port] { return std::make_unique<TcpStream>("127.0.0.1", port, 500); };
  }
  NdiClient client(opener, cc, "ndi-sim");

  GuideRunResult r;
  r.rss_start_kib = rss_start;
  std::vector<std::int64_t> done_ns(slots, 0);
  const std::int64_t t0 = host_now_ns();
  std::int64_t t_end = t0;
  client.start();
  std::thread consumer([&] {
    TrackerSample s;
    std::uint64_t last_max = 0, last_head = 0;
    const auto give_up_ns = host_now_ns() + 600'000'000'000LL;  // 10 minutes: a stuck run ends
    int idle = 0;
    while (last_max < options.frames && host_now_ns() < give_up_ns) {
      if (!client.samples().try_pop(s)) {  // spin briefly, then sleep: leave the cores to the I/O threads
        if (++idle < 64) {
          std::this_thread::yield();
        } else {
          std::this_thread::sleep_for(std::chrono::microseconds(20));
        }
        continue;
      }
      idle = 0;
      session.ingest(s);
      const bool is_max = std::string_view(s.name()) == "maxilla";
      std::uint64_t& last = is_max ? last_max : last_head;
      if (s.device_frame != last + 1) ++(is_max ? r.out_of_order : r.head_out_of_order);
      last = s.device_frame;
      if (!is_max) continue;
      const std::int64_t now = host_now_ns();
      const GuidanceReading res = session.evaluate(now);
      const std::int64_t after = host_now_ns();
      ++r.evaluations;
      if (res.valid()) {
        ++r.valid_readings;
        for (const PointDiscrepancy& p : res.reading->points) r.max_discrepancy_mm = std::max(r.max_discrepancy_mm, p.distance_mm);
      } else {
        if (r.invalid_readings++ == 0) r.first_invalid_reason = res.reason;
      }
      if (s.device_frame < slots) done_ns[s.device_frame] = after;
      r.last_frame = s.device_frame;
      t_end = after;
      if (options.warmup_frames > 0 && r.evaluations == options.warmup_frames) r.rss_warm_kib = rss_kib();
    }
  });
  consumer.join();
  r.rss_end_kib = rss_kib();
  client.stop();
  r.client = client.stats();
  r.wall_s = static_cast<double>(t_end - t0) * 1e-9;
  sim.reset();  // the simulator thread has stopped: every observer write is visible
  for (std::size_t f = 1; f < slots; ++f) {
    const std::int64_t w = written_ns[f].load(std::memory_order_acquire);
    if (done_ns[f] != 0 && w != 0) r.latency_ns.push_back(done_ns[f] - w);
  }
  return r;
}

/// The q-quantile (0..1) of `v` (sorted copy; nearest rank); 0 when empty.
inline double quantile(std::vector<std::int64_t> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  return static_cast<double>(v[std::min(k, v.size() - 1)]);
}

}  // namespace og::bench
