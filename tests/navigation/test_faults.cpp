// Tracker faults through the simulators (issue 9, "Faults"): the guide state - TransformChain on
// the LatestPerTool of a live NdiClient / IgtlClient - must be invalid once its inputs are older
// than the staleness limit, recover by itself, and never give a reading from a sample older than
// the limit. Every evaluation is checked against the host times of the samples it used (not
// against wall-clock expectations); waits only bound how long a test may take.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "../../bench/guide_pipeline.h"
#include "navigation/igtl_client.h"
#include "navigation/igtl_server.h"
#include "navigation/ndi_device.h"
#include "navigation/ndi_simulator.h"
#include "navigation/ring_buffer.h"
#include "navigation/transform_chain.h"

namespace {

using namespace og::nav;
using namespace std::chrono_literals;

constexpr std::int64_t kLimitNs = 100'000'000;  // ChainOptions::max_age_ns default: 100 ms

// The guide of a live source: drains the ring into LatestPerTool and evaluates the chain at the
// host clock plus `clock_offset_ns`, checking every evaluation against its inputs.
class Guide {
 public:
  Guide(TrackerSource& source, const SimTool& head, const SimTool& maxilla)
      : source_(source), chain_(make_chain(head, maxilla)) {}

  /// One evaluation; the checks are gtest expectations.
  ChainResult step(std::int64_t clock_offset_ns = 0) {
    TrackerSample s;
    while (source_.samples().try_pop(s)) latest_.update(s);
    return evaluate_at(og::nav::host_now_ns() + clock_offset_ns);
  }

  /// The evaluation at `now_ns` with the held samples (no draining).
  ChainResult evaluate_at(std::int64_t now_ns) {
    const auto head = latest_.find("head", now_ns);
    const auto maxilla = latest_.find("maxilla", now_ns);
    ChainResult r = chain_.evaluate(head ? std::optional<PoseSample>(pose_sample(head->sample)) : std::nullopt,
                                    maxilla ? std::optional<PoseSample>(pose_sample(maxilla->sample)) : std::nullopt, now_ns);
    if (r.valid()) {
      ++valid;
      // A reading only from present, visible samples whose age (now - their host time, stamped
      // on reception) is within the limit either way.
      EXPECT_TRUE(head && maxilla);
      if (head && maxilla) {
        for (const ToolReading* t : {&*head, &*maxilla}) {
          EXPECT_EQ(t->sample.status, ToolStatus::Ok) << t->sample.name();
          EXPECT_EQ(t->age_ns, now_ns - t->sample.host_time_ns);
          EXPECT_LE(t->age_ns, kLimitNs) << t->sample.name() << ": a reading from a stale sample";
          EXPECT_GE(t->age_ns, -kLimitNs) << t->sample.name();
        }
      }
      EXPECT_TRUE(r.reason.empty());
    } else {
      ++invalid;
      EXPECT_FALSE(r.reading.has_value());
      EXPECT_FALSE(r.reason.empty());
      last_reason = r.reason;
      // Invalid because stale: record how old the held maxilla / head sample was at that moment.
      if (r.reason.find(" old (limit") != std::string::npos) {
        ++stale;
        const std::int64_t oldest = std::max(head ? head->age_ns : 0, maxilla ? maxilla->age_ns : 0);
        if (first_stale_age_ns == 0) first_stale_age_ns = oldest;
        EXPECT_GT(oldest, kLimitNs) << "called stale before the limit: " << r.reason;
      }
    }
    return r;
  }

  /// Steps every ~1 ms until `done(result)` or `limit` passes; false on the limit.
  bool run_until(const std::function<bool(const ChainResult&)>& done, std::chrono::milliseconds limit = 10'000ms,
                 std::int64_t clock_offset_ns = 0) {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < end) {
      if (done(step(clock_offset_ns))) return true;
      std::this_thread::sleep_for(1ms);
    }
    return false;
  }

  /// Steps for `duration`.
  void run_for(std::chrono::milliseconds duration) {
    run_until([](const ChainResult&) { return false; }, duration);
  }

  /// Steps until `n` more valid readings were seen.
  bool until_valid(std::uint64_t n, std::chrono::milliseconds limit = 10'000ms) {
    const std::uint64_t target = valid + n;
    return run_until([&](const ChainResult&) { return valid >= target; }, limit);
  }

  /// The held sample of `tool`.
  std::optional<ToolReading> held(const char* tool, std::int64_t now_ns) const { return latest_.find(tool, now_ns); }

  std::uint64_t valid = 0, invalid = 0, stale = 0;  ///< evaluations by outcome
  std::int64_t first_stale_age_ns = 0;               ///< held age at the first stale evaluation
  std::string last_reason;                           ///< reason of the last invalid evaluation

 private:
  static TransformChain make_chain(const SimTool& head, const SimTool& maxilla) {
    const Eigen::Isometry3d T_ct_tracker = Eigen::Translation3d(10, -150, 1300) * Eigen::Isometry3d::Identity();
    const Eigen::Isometry3d head0 = sim_pose(head, 0), max0 = sim_pose(maxilla, 0);
    return TransformChain(calibrate_chain(T_ct_tracker, max0, head0, head0, max0), og::bench::guide_plan(), "maxilla");
  }

  TrackerSource& source_;
  TransformChain chain_;
  LatestPerTool latest_;
};

bool contains(const std::string& text, const char* part) { return text.find(part) != std::string::npos; }

// The bench pipeline's two tools (head, maxilla gliding) with a 400 Hz simulated camera.
NdiSimulatorConfig ndi_sim() {
  NdiSimulatorConfig c = og::bench::guide_simulator(1'000'000, 400.0);
  c.tools[0].name = "head";
  c.tools[1].name = "maxilla";
  return c;
}

struct NdiRig {
  NdiSimulatorConfig cfg = ndi_sim();
  std::unique_ptr<NdiSimulator> sim = NdiSimulator::listen_tcp(cfg);
  std::unique_ptr<NdiClient> client;
  std::unique_ptr<Guide> guide;

  NdiRig() {
    NdiClientConfig cc;
    cc.tool_names = {"head", "maxilla"};
    cc.nominal_frame_rate_hz = 400.0;
    cc.reply_timeout_ms = 100;
    cc.break_reply_timeout_ms = 20;
    cc.max_consecutive_errors = 3;
    cc.retry_delay_ms = 20;
    const std::uint16_t port = sim->tcp_port();
    client = std::make_unique<NdiClient>([port] { return std::make_unique<TcpStream>("127.0.0.1", port, 200); }, cc, "ndi-sim");
    guide = std::make_unique<Guide>(*client, cfg.tools[0], cfg.tools[1]);
    client->start();
  }
  ~NdiRig() { client->stop(); }
};

TEST(FaultNdi, DisconnectMidSessionIsInvalidWithinTheLimitAndReconnectsByItself) {
  NdiRig rig;
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
  rig.sim->unplug();
  ASSERT_TRUE(rig.guide->run_until([&](const ChainResult&) { return rig.client->state() == SourceState::LostContact; }));
  // Whatever arrived before the cable was pulled ages past the limit: stale, never a number.
  ASSERT_TRUE(rig.guide->run_until([](const ChainResult& r) { return !r.valid() && contains(r.reason, " old (limit"); }))
      << rig.guide->last_reason;
  EXPECT_GT(rig.guide->first_stale_age_ns, kLimitNs);
  const std::uint64_t valid_before = rig.guide->valid;
  rig.guide->run_for(200ms);
  EXPECT_EQ(rig.guide->valid, valid_before) << "a reading while the tracker was unplugged";
  EXPECT_EQ(rig.client->stats().sessions, 1u);
  rig.sim->replug();
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
  EXPECT_EQ(rig.client->state(), SourceState::Tracking);
  EXPECT_EQ(rig.client->stats().sessions, 2u);
  EXPECT_GE(rig.client->stats().lost_contact, 1u);
}

TEST(FaultNdi, StalledRepliesAreStaleThenTrackingResumesWithoutReconnecting) {
  NdiRig rig;
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
  rig.sim->drop_next_replies(2);  // two 100 ms reply timeouts: 200 ms without samples, < 3 in a row
  ASSERT_TRUE(rig.guide->run_until([](const ChainResult& r) { return !r.valid() && contains(r.reason, " old (limit"); }))
      << rig.guide->last_reason;
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
  const SourceStats st = rig.client->stats();
  EXPECT_GE(st.timeouts, 2u);
  EXPECT_EQ(st.lost_contact, 0u);
  EXPECT_EQ(st.sessions, 1u);
}

TEST(FaultNdi, CrcErrorsAreCountedThenManyInARowReinitialise) {
  NdiRig rig;
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
  rig.sim->corrupt_next_crcs(2);
  ASSERT_TRUE(rig.guide->run_until([&](const ChainResult&) { return rig.client->stats().crc_errors >= 2; }));
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
  EXPECT_EQ(rig.client->stats().sessions, 1u);
  rig.sim->corrupt_next_crcs(20);  // every reply bad: lost contact, re-initialisation
  ASSERT_TRUE(rig.guide->run_until([&](const ChainResult&) { return rig.client->stats().sessions >= 2; }));
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
  EXPECT_GE(rig.client->stats().lost_contact, 1u);
  EXPECT_GE(rig.client->stats().crc_errors, 5u);
}

TEST(FaultNdi, TruncatedRepliesAreCountedAndTrackingResumes) {
  NdiRig rig;
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
  rig.sim->truncate_next_replies(2);
  ASSERT_TRUE(rig.guide->run_until([&](const ChainResult&) {
    const SourceStats st = rig.client->stats();
    return st.timeouts + st.other_errors >= 2;
  }));
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
  EXPECT_EQ(rig.client->stats().lost_contact, 0u);
}

TEST(FaultNdi, MissingToolIsInvalidAtOnceNamingItAndRecovers) {
  NdiRig rig;
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
  rig.sim->set_missing(0x0B, true);  // the maxilla marker
  ASSERT_TRUE(rig.guide->run_until([](const ChainResult& r) { return !r.valid(); })) << "never invalid";
  EXPECT_TRUE(contains(rig.guide->last_reason, "maxilla marker: not visible")) << rig.guide->last_reason;
  // A Missing sample is the newest one held: invalid while it lasts (checked in every step), not
  // stale-then-invalid.
  const std::uint64_t valid_before = rig.guide->valid;
  rig.guide->run_for(150ms);
  EXPECT_EQ(rig.guide->valid, valid_before);
  EXPECT_TRUE(contains(rig.guide->last_reason, "maxilla marker: not visible")) << rig.guide->last_reason;
  rig.sim->set_missing(0x0B, false);
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
}

TEST(FaultNdi, HostClockJumpsGiveNoReadingAndRecover) {
  NdiRig rig;
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
  // host_now_ns() is steady_clock (it cannot jump), so the jump is in the guide's now_ns.
  for (const std::int64_t jump_ns : {3'000'000'000LL, -3'000'000'000LL, 60'000'000'000LL}) {
    SCOPED_TRACE(jump_ns);
    const ChainResult r = rig.guide->step(jump_ns);
    EXPECT_FALSE(r.valid());
    EXPECT_TRUE(contains(r.reason, jump_ns > 0 ? " old (limit" : " in the future (limit")) << r.reason;
    // The ages LatestPerTool reports follow the jumped clock.
    const std::int64_t now = og::nav::host_now_ns() + jump_ns;
    const auto m = rig.guide->held("maxilla", now);
    ASSERT_TRUE(m.has_value());
    EXPECT_EQ(m->age_ns, now - m->sample.host_time_ns);
    EXPECT_GT(m->age_ns > 0 ? m->age_ns : -m->age_ns, 2'000'000'000LL);
  }
  ASSERT_TRUE(rig.guide->until_valid(20)) << rig.guide->last_reason;  // the clock is back: fresh again
  // The boundary, exactly, against the held samples' host times.
  rig.client->stop();
  const std::int64_t t = og::nav::host_now_ns();
  const auto h = rig.guide->held("head", t), m = rig.guide->held("maxilla", t);
  ASSERT_TRUE(h && m);
  const std::int64_t older = std::min(h->sample.host_time_ns, m->sample.host_time_ns);
  const std::int64_t newer = std::max(h->sample.host_time_ns, m->sample.host_time_ns);
  ASSERT_LT(newer - older, kLimitNs);
  EXPECT_TRUE(rig.guide->evaluate_at(older + kLimitNs).valid());
  EXPECT_FALSE(rig.guide->evaluate_at(older + kLimitNs + 1).valid());
  EXPECT_TRUE(rig.guide->evaluate_at(newer - kLimitNs).valid());
  EXPECT_FALSE(rig.guide->evaluate_at(newer - kLimitNs - 1).valid());
}

// OpenIGTLink: the colleague's IgtlServer streaming TRANSFORM for "head" and "maxilla" at 400 Hz.
struct IgtlRig {
  IgtlServerConfig cfg;
  std::unique_ptr<IgtlServer> server;
  std::unique_ptr<IgtlClient> client;
  std::unique_ptr<Guide> guide;

  IgtlRig() {
    const NdiSimulatorConfig tools = ndi_sim();
    cfg.tools = tools.tools;
    cfg.message = IgtlServerConfig::Message::Transform;
    cfg.frame_rate_hz = 400.0;
    server = IgtlServer::listen(cfg);
    IgtlClientConfig cc;
    cc.host = "127.0.0.1";
    cc.port = server->port();
    cc.accept_names = {"head", "maxilla"};
    cc.retry_delay_ms = 20;
    client = std::make_unique<IgtlClient>(cc);
    guide = std::make_unique<Guide>(*client, cfg.tools[0], cfg.tools[1]);
    client->start();
  }
  ~IgtlRig() { client->stop(); }
};

TEST(FaultIgtl, StallThenDisconnectIsStaleAndReconnectsByItself) {
  IgtlRig rig;
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
  rig.server->stall_for_ms(400);
  ASSERT_TRUE(rig.guide->run_until([](const ChainResult& r) { return !r.valid() && contains(r.reason, " old (limit"); }))
      << rig.guide->last_reason;
  EXPECT_GT(rig.guide->first_stale_age_ns, kLimitNs);
  rig.server->disconnect_client();
  ASSERT_TRUE(rig.guide->run_until([&](const ChainResult&) { return rig.client->source_stats().sessions >= 2; }));
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
  EXPECT_GE(rig.client->source_stats().lost_contact, 1u);
}

TEST(FaultIgtl, MissingToolGoesStaleWithinTheLimitAndRecovers) {
  IgtlRig rig;
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
  rig.server->set_missing("maxilla", true);  // left out of the messages: its samples stop
  ASSERT_TRUE(rig.guide->run_until([](const ChainResult& r) { return !r.valid(); })) << "never invalid";
  EXPECT_TRUE(contains(rig.guide->last_reason, "maxilla marker: sample")) << rig.guide->last_reason;
  EXPECT_GT(rig.guide->first_stale_age_ns, kLimitNs);
  const std::uint64_t valid_before = rig.guide->valid;
  rig.guide->run_for(150ms);
  EXPECT_EQ(rig.guide->valid, valid_before);
  rig.server->set_missing("maxilla", false);
  ASSERT_TRUE(rig.guide->until_valid(50)) << rig.guide->last_reason;
}

// Soak (issue 9, "Long runs"), not timed: the bench pipeline for 60 s simulated at 400 Hz
// (24000 frames, compressed), every frame evaluated in order, and the resident set after a 10 s
// warm-up grows by less than 1 MiB to the end (the pipeline allocates everything it keeps before
// the warm-up ends; a leak of one small allocation per frame would be >= 24000 * 16 bytes = 375
// KiB, per sample with its reading several MiB). Under ASan (its quarantine holds freed blocks)
// and TSan (shadow memory) RSS is not the program's: the bound is checked only without them.
TEST(Soak, GuideSixtySecondsSimulatedKeepsConstantMemory) {
  og::bench::GuideRunOptions o;
  o.frames = 24'000;
  o.warmup_frames = 4'000;
  const og::bench::GuideRunResult r = og::bench::run_guide(o);
  // Compressed time keeps the ring near full; on a loaded machine (or under a sanitizer) a sample
  // can wait in it past the 100 ms limit (an invalid reading, as it must be) or, after the
  // client's 50 ms wait for room, be dropped. Memory is the subject here; NdiGuide.* and the
  // fault tests check the readings.
  EXPECT_GE(r.last_frame, 24'000u);
  EXPECT_GE(r.evaluations + r.client.dropped, 24'000u);
  EXPECT_EQ(r.valid_readings + r.invalid_readings, r.evaluations);
  EXPECT_GT(r.valid_readings, r.evaluations / 2) << r.first_invalid_reason;
  ASSERT_GT(r.rss_start_kib, 0);
  ASSERT_GT(r.rss_warm_kib, 0);
  ASSERT_GT(r.rss_end_kib, 0);
  RecordProperty("rss_start_kib", std::to_string(r.rss_start_kib));
  RecordProperty("rss_warm_kib", std::to_string(r.rss_warm_kib));
  RecordProperty("rss_end_kib", std::to_string(r.rss_end_kib));
  std::printf("RSS start %lld KiB, after warm-up %lld KiB, end %lld KiB\n", static_cast<long long>(r.rss_start_kib),
              static_cast<long long>(r.rss_warm_kib), static_cast<long long>(r.rss_end_kib));
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "RSS under a sanitizer is the sanitizer's; the bound is checked in the plain build";
#else
  EXPECT_LT(r.rss_end_kib - r.rss_warm_kib, 1024) << "resident set grew after the warm-up";
#endif
}

}  // namespace
