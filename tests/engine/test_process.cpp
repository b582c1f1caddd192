// run_process (engine/process.h): a child's exit status and output, a crash, the deadline and a
// cancel, against /bin/sh doing each of them.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "engine/error.h"
#include "engine/process.h"

namespace {

TEST(Process, GivesTheExitStatusAndTheOutputOfBothStreams) {
  const og::ProcessResult r = og::run_process({"/bin/sh", "-c", "echo out; echo err >&2; exit 3"}, 10);
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.output.find("out\n"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("err\n"), std::string::npos) << r.output;
  EXPECT_EQ(r.describe(10), "exit status 3");
  EXPECT_TRUE(og::run_process({"/bin/sh", "-c", "exit 0"}, 10).ok());
}

TEST(Process, ACrashNamesItsSignal) {
  const og::ProcessResult r = og::run_process({"/bin/sh", "-c", "kill -SEGV $$"}, 10);
  EXPECT_EQ(r.signal, SIGSEGV);
  EXPECT_EQ(r.exit_code, -1);
  EXPECT_EQ(r.describe(10), "killed by SIGSEGV");
}

TEST(Process, IsKilledAtItsDeadlineEvenWithItsOutputClosed) {
  const auto t0 = std::chrono::steady_clock::now();
  const og::ProcessResult r = og::run_process({"/bin/sh", "-c", "exec >&- 2>&-; sleep 30"}, 0.3);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_TRUE(r.timed_out);
  EXPECT_EQ(r.exit_code, -1);
  EXPECT_LT(s, 20.0) << "it waited for the sleep";
  EXPECT_EQ(r.describe(0.3), "did not finish within 0 s");
}

TEST(Process, StopsWhenCancelled) {
  std::atomic<bool> cancel{false};
  std::thread t([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    cancel = true;
  });
  const og::ProcessResult r = og::run_process({"/bin/sh", "-c", "sleep 30"}, 60, &cancel);
  t.join();
  EXPECT_TRUE(r.cancelled);
  EXPECT_EQ(r.describe(60), "cancelled");
}

TEST(Process, AProgramThatCannotRunIsAnErrorNamingIt) {
  try {
    og::run_process({"/nonexistent/tool", "x"}, 1);
    FAIL() << "no error";
  } catch (const og::IoError& e) {
    EXPECT_EQ(e.path(), "/nonexistent/tool");
  }
  EXPECT_THROW(og::run_process({}, 1), og::ArgumentError);
  EXPECT_THROW(og::run_process({"/bin/sh"}, 0), og::ArgumentError);
  EXPECT_FALSE(og::self_executable().empty());
}

}  // namespace
