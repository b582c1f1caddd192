// run_isolated (engine/isolated.h): the child's bytes come back whole, its errors come back with
// their type and text, and a child that crashes or runs out of memory is an IoError here while this
// process goes on.
#include <gtest/gtest.h>

#include <csignal>
#include <cstdlib>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

#include "engine/error.h"
#include "engine/isolated.h"

namespace {

using og::IoError;
using og::run_isolated;

std::string io_error_text(const std::function<std::string()>& work, const og::IsolationLimits& limits = {}) {
  try {
    run_isolated("subject.dcm", work, limits);
  } catch (const IoError& e) {
    return e.what();
  }
  return "no IoError";
}

TEST(Isolated, ReturnsTheChildsBytesWhole) {
  // 24 MiB, more than any pipe buffer, every byte a function of its index.
  const std::size_t n = std::size_t(24) << 20;
  const std::string got = run_isolated("x", [n] {
    std::string s(n, '\0');
    for (std::size_t i = 0; i < n; ++i) s[i] = char((i * 2654435761u) >> 13);
    return s;
  });
  ASSERT_EQ(got.size(), n);
  std::size_t wrong = 0;
  for (std::size_t i = 0; i < n; ++i) wrong += got[i] != char((i * 2654435761u) >> 13);
  EXPECT_EQ(wrong, 0u);
  EXPECT_EQ(run_isolated("x", [] { return std::string(); }), "");
}

TEST(Isolated, TheChildWorksOnACopyOfThisProcess) {
  int counter = 41;
  EXPECT_EQ(run_isolated("x", [&counter] { return std::to_string(++counter); }), "42");
  EXPECT_EQ(counter, 41);  // the child's change stayed in the child
  EXPECT_NE(run_isolated("x", [] { return std::to_string(::getpid()); }), std::to_string(::getpid()));
}

TEST(Isolated, ErrorsComeBackWithTheirTypeAndText) {
  try {
    run_isolated("subject", [] () -> std::string { throw IoError("/data/ct/IM0007.dcm", "truncated DICOM file: it ends early"); });
    FAIL() << "no exception";
  } catch (const IoError& e) {
    EXPECT_EQ(e.path(), "/data/ct/IM0007.dcm");
    EXPECT_STREQ(e.what(), "/data/ct/IM0007.dcm: truncated DICOM file: it ends early");
  }
  try {
    run_isolated("subject", [] () -> std::string { throw og::ArgumentError("series_uid must not be blank"); });
    FAIL() << "no exception";
  } catch (const og::ArgumentError& e) {
    EXPECT_STREQ(e.what(), "series_uid must not be blank");
  }
  EXPECT_EQ(io_error_text([] () -> std::string { throw std::runtime_error("GDCM said no"); }), "subject.dcm: GDCM said no");
}

TEST(Isolated, ACrashIsAnErrorNamingTheSignalAndThisProcessGoesOn) {
  og::IsolationLimits limits;
  limits.crash_message = "the decoder crashed";
  // (Also under a sanitizer, whose SEGV handler the child drops.)
  EXPECT_EQ(io_error_text([] () -> std::string { std::raise(SIGSEGV); return "unreached"; }, limits),
            "subject.dcm: the decoder crashed (signal 11, SIGSEGV: Segmentation fault)");
  EXPECT_EQ(io_error_text([] () -> std::string { std::abort(); }, limits),
            "subject.dcm: the decoder crashed (signal 6, SIGABRT: Aborted)");
  EXPECT_EQ(io_error_text([] () -> std::string { ::_exit(7); }, limits),
            "subject.dcm: the decoder crashed (the reader process ended with exit status 7 and no result)");
  // Threads of this process do not stop the child, and the child's threads end with it.
  std::thread busy([] { std::this_thread::sleep_for(std::chrono::milliseconds(200)); });
  EXPECT_EQ(run_isolated("x", [] {
              std::thread t([] {});
              t.join();
              return std::string("threads ok");
            }),
            "threads ok");
  busy.join();
}

TEST(Isolated, TheMemoryCapTurnsAHugeAllocationIntoAnError) {
  if (!og::isolation_caps_memory()) GTEST_SKIP() << "sanitizer build: RLIMIT_AS is not applied (shadow memory), as isolated.h says";
  og::IsolationLimits limits;
  limits.memory_bytes = std::size_t(512) << 20;
  const std::string text = io_error_text([] {
    std::vector<char> huge(std::size_t(3) << 30, 1);  // 3 GiB, what a corrupt length claims
    return std::to_string(huge.back());
  }, limits);
  EXPECT_EQ(text, "subject.dcm: out of memory while reading (the reader process may take 512 MiB more than this "
                  "one; a corrupt file claiming huge sizes?)");
  // Under the cap, the same work in a smaller size succeeds, also when this process already maps
  // more than the cap (the cap is on top of it).
  std::vector<char> ballast(std::size_t(768) << 20, 2);
  EXPECT_EQ(run_isolated("x", [] { return std::to_string(std::vector<char>(std::size_t(64) << 20, 1).back()); }, limits), "1");
  EXPECT_EQ(ballast.back(), 2);
}

TEST(Isolated, TheDefaultCapIsThreeQuartersOfMemoryAndAtLeastOneGiB) {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
  ASSERT_GT(pages, 0);
  const std::size_t physical = std::size_t(pages) * std::size_t(page);
  EXPECT_EQ(og::default_isolation_memory_bytes(), std::max(std::size_t(1) << 30, physical / 4 * 3));
}

}  // namespace
