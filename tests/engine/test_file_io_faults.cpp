// write_file_atomic on a read-only folder, a full disk and a file-size limit: a message that names
// the file and the reason, the old file intact, no temporary file left.
#include <gtest/gtest.h>
#include <sched.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <functional>
#include <string>

#include "engine/error.h"
#include "engine/file_io.h"
#include "test_support.h"

namespace fs = std::filesystem;

namespace {

/// The IoError message of saving `bytes` to `path` ("no error" when it succeeded).
std::string save_error(const std::string& path, const std::string& bytes) {
  try {
    og::write_file_atomic(path, bytes);
  } catch (const og::IoError& e) {
    return e.what();
  }
  return "no error";
}

bool has(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

}  // namespace

TEST(FileIoFaults, AReadOnlyFolderGetsAPermissionMessageAndTheOldFileStays) {
  og::test::TempFolder dir;  // root's, 0755: nobody may not create files in it
  const std::string target = dir.file("plan.ogplan");
  og::test::write_bytes(target, "old plan\n");
  const std::string msg = og::test::run_as_nobody([&] { return save_error(target, "new plan\n"); });
  if (msg.rfind("SKIP", 0) == 0) GTEST_SKIP() << msg;
  EXPECT_TRUE(has(msg, target)) << msg;
  EXPECT_TRUE(has(msg, "Permission denied")) << msg;
  EXPECT_TRUE(has(msg, "cannot create a file in folder")) << msg;
  EXPECT_EQ(og::test::read_bytes(target), "old plan\n");
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"plan.ogplan"});
}

TEST(FileIoFaults, AFullDiskSaysDiskFullKeepsTheOldFileAndLeavesNoTemporaryFile) {
  og::test::TempFolder dir;
  const fs::path mnt = dir.path() / "small";
  fs::create_directories(mnt);
  // A private 64 KiB tmpfs in a child's own mount namespace (nothing outlives the child).
  const std::string r = og::test::run_in_child([&]() -> std::string {
    if (::unshare(CLONE_NEWNS) != 0) return std::string("SKIP: unshare: ").append(std::strerror(errno));
    if (::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0)
      return std::string("SKIP: mount --make-rprivate: ").append(std::strerror(errno));
    if (::mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=64k") != 0)
      return std::string("SKIP: mount tmpfs: ").append(std::strerror(errno));
    const std::string target = (mnt / "plan.ogplan").string();
    og::write_file_atomic(target, std::string("old plan\n"));
    const std::string msg = save_error(target, std::string(size_t(1) << 20, 'x'));  // 1 MiB onto 64 KiB
    std::string entries;
    for (const auto& e : fs::directory_iterator(mnt)) entries += e.path().filename().string() + ";";
    return msg + "|" + og::test::read_bytes(target) + "|" + entries;
  });
  if (r.rfind("SKIP", 0) == 0) GTEST_SKIP() << r;
  const std::string target = (mnt / "plan.ogplan").string();
  EXPECT_TRUE(has(r, target + ": disk full while writing (No space left on device)|old plan\n|plan.ogplan;")) << r;
}

TEST(FileIoFaults, AFileSizeLimitSaysFileTooLargeAndKeepsTheOldFile) {
  og::test::TempFolder dir;
  const std::string target = dir.file("plan.ogplan");
  og::test::write_bytes(target, "old plan\n");
  const std::string msg = og::test::run_in_child([&] {
    ::signal(SIGXFSZ, SIG_IGN);  // else the kernel kills the process at the limit
    const rlimit lim{4096, 4096};
    ::setrlimit(RLIMIT_FSIZE, &lim);
    return save_error(target, std::string(65536, 'x'));
  });
  EXPECT_TRUE(has(msg, target + ": file too large while writing (File too large)")) << msg;
  EXPECT_EQ(og::test::read_bytes(target), "old plan\n");
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"plan.ogplan"});
}

TEST(FileIoFaults, ADeviceAtTheTargetIsNeverReplaced) {
  const std::string msg = save_error("/dev/full", "x");
  EXPECT_TRUE(has(msg, "/dev/full: exists and is not a regular file")) << msg;
  EXPECT_TRUE(fs::is_character_file("/dev/full"));
}

TEST(FileIoFaults, AMissingFolderIsNamed) {
  const std::string msg = save_error("/no/such/folder/plan.ogplan", "x");
  EXPECT_TRUE(has(msg, "/no/such/folder/plan.ogplan: cannot create a file in folder '/no/such/folder' (No such file or directory)"))
      << msg;
}
