// write_file_atomic under SIGKILL: a child process saves a large file in a loop and is killed at
// random (seeded) moments; after every kill the target holds one complete version, byte for byte.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <thread>

#include "engine/file_io.h"
#include "test_support.h"

namespace fs = std::filesystem;

namespace {

constexpr size_t kFileBytes = size_t(1) << 20;  // 1 MiB: the write and fsync take milliseconds

/// Version k of the file: "version <k>\n" then kFileBytes bytes of a k-seeded pattern.
std::string version_bytes(std::uint32_t k) {
  std::string s = "version " + std::to_string(k) + "\n";
  s.resize(kFileBytes);
  std::uint32_t x = k * 2654435761u + 12345u;
  for (size_t i = 32; i < s.size(); ++i) {
    x = x * 1664525u + 1013904223u;
    s[i] = char(x >> 24);
  }
  return s;
}

/// The version the bytes are, exactly; -1 when they are no complete version.
long version_of(const std::string& bytes) {
  unsigned k = 0;
  if (std::sscanf(bytes.c_str(), "version %u\n", &k) != 1) return -1;
  return bytes == version_bytes(k) ? long(k) : -1;
}

/// The temporary files write_file_atomic left in `folder` for file `name`.
int leftover_temps(const fs::path& folder, const std::string& name) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(folder))
    if (e.path().filename().string().rfind("." + name + ".tmp-", 0) == 0) ++n;
  return n;
}

}  // namespace

TEST(FileIoKill, AChildKilledWhileSavingLeavesTheOldOrTheNewFileWhole) {
  og::test::TempFolder dir;
  const std::string target = (dir.path() / "plan.ogplan").string();
  og::write_file_atomic(target, version_bytes(0));

  std::mt19937 rng(20261212u);  // seeded: the same kill moments every run
  std::uniform_int_distribution<int> delay_us(0, 250000);
  long last = 0;
  int kills = 0, kills_mid_write = 0;
  for (int round = 0; round < 60; ++round) {
    const int temps_before = leftover_temps(dir.path(), "plan.ogplan");
    int ready[2];
    ASSERT_EQ(::pipe(ready), 0);
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      ::close(ready[0]);
      const char go = 'g';
      if (::write(ready[1], &go, 1) != 1) ::_exit(3);
      for (std::uint32_t k = std::uint32_t(last) + 1;; ++k) {
        try {
          og::write_file_atomic(target, version_bytes(k));
        } catch (...) {
          ::_exit(2);
        }
      }
    }
    ::close(ready[1]);
    char go = 0;
    ASSERT_EQ(::read(ready[0], &go, 1), 1);
    ::close(ready[0]);
    std::this_thread::sleep_for(std::chrono::microseconds(delay_us(rng)));
    if (leftover_temps(dir.path(), "plan.ogplan") > temps_before) ++kills_mid_write;  // a save was under way
    ASSERT_EQ(::kill(child, SIGKILL), 0);
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "the child stopped by itself: " << status;
    ++kills;

    const long v = version_of(og::test::read_bytes(target));
    ASSERT_GE(v, 0) << "after kill " << kills << " the file is no complete version";
    ASSERT_GE(v, last) << "after kill " << kills << " an older version came back";
    last = v;
  }
  EXPECT_GE(kills, 50);
  EXPECT_GT(kills_mid_write, 0) << "no kill landed during a save";
  EXPECT_GT(last, 0) << "no save completed between kills";
  // Killed saves leave their temporary files (nothing can remove them from a killed process);
  // they have unique names, so the next save neither reads nor trips over them.
  const int temps = leftover_temps(dir.path(), "plan.ogplan");
  EXPECT_LE(temps, kills);
  og::write_file_atomic(target, version_bytes(999));
  EXPECT_EQ(version_of(og::test::read_bytes(target)), 999);
  EXPECT_EQ(leftover_temps(dir.path(), "plan.ogplan"), temps);
  std::printf("[ figures  ] %d kills, %d during a save, last version %ld, %d temporary files left\n", kills, kills_mid_write,
              last, temps);
}
