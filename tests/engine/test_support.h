#pragma once
// Small helpers shared by the engine tests: synthetic volumes and meshes, the sample case, scratch
// folders and whole-file reads and writes, the expected values that make_test_data writes, and
// the message of an og::IoError.
#include <gtest/gtest.h>
#include <grp.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "engine/error.h"
#include "engine/mesh.h"
#include "engine/mesh_ops.h"
#include "engine/paths.h"
#include "engine/volume.h"

namespace og::test {

/// A volume of dims n with values round(scale * f(p_mm)) clamped to int16, where p_mm is the voxel's
/// position through the given spacing/origin/direction.
inline Volume make_volume(std::array<int, 3> n, Eigen::Vector3d spacing, const std::function<double(const Eigen::Vector3d&)>& f,
                          Eigen::Matrix3d direction = Eigen::Matrix3d::Identity(),
                          Eigen::Vector3d origin = Eigen::Vector3d::Zero()) {
  Volume v;
  v.dims = n;
  v.spacing_mm = spacing;
  v.direction = direction;
  v.origin_mm = origin;
  v.voxels.resize(v.voxel_count());
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j)
      for (int i = 0; i < n[0]; ++i) {
        const double x = f(v.position_mm(i, j, k));
        v.voxels[v.index(i, j, k)] = int16_t(std::lround(std::clamp(x, -32768.0, 32767.0)));
      }
  return v;
}

/// Path of the sample case; fails the calling test, saying how to install it, when it is missing.
#define OG_REQUIRE_SAMPLE(var)                                                                     \
  const std::string var = og::sample_case_path();                                                  \
  if (!std::filesystem::exists(var)) GTEST_FAIL() << "sample case missing at " << var              \
                                                  << ": run tools/fetch-sample.sh"

/// The unit cube [0,1]^3: og::make_box's 8 vertices and 12 outward triangles. Tests address its
/// vertices and triangles by index (vertex i at (i & 1, (i >> 1) & 1, (i >> 2) & 1)).
inline Mesh unit_cube() { return make_box(Eigen::Vector3f::Zero(), Eigen::Vector3f::Ones()); }

/// A fresh, empty folder for one test (named after it), removed afterwards with everything in it,
/// read-only folders included. Readable and searchable by everyone, so that a child process that
/// dropped root to nobody can reach it.
class TempFolder {
  static int& counter() {
    static int n = 0;
    return n;
  }

 public:
  TempFolder() {
    namespace fs = std::filesystem;
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::path(::testing::TempDir()) /
            ("og_" + std::string(info->test_suite_name()) + "_" + info->name() + "_" + std::to_string(::getpid()) + "_" +
             std::to_string(counter()++));  // several in one test are distinct
    fs::remove_all(path_);
    fs::create_directories(path_);
    fs::permissions(path_, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                               fs::perms::others_read | fs::perms::others_exec);
  }
  ~TempFolder() {
    namespace fs = std::filesystem;
    std::error_code ec;
    fs::permissions(path_, fs::perms::owner_all, fs::perm_options::add, ec);
    for (const auto& e : fs::recursive_directory_iterator(path_, ec))
      if (e.is_directory(ec)) fs::permissions(e.path(), fs::perms::owner_all, fs::perm_options::add, ec);
    fs::remove_all(path_, ec);
  }
  TempFolder(const TempFolder&) = delete;
  TempFolder& operator=(const TempFolder&) = delete;

  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }
  /// Names in the folder (or in `sub`), sorted.
  std::vector<std::string> entries(const std::filesystem::path& sub = {}) const {
    std::vector<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(sub.empty() ? path_ : sub))
      names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  }

 private:
  std::filesystem::path path_;
};

/// Replaces the file at `path` with `bytes`; fails the calling test if it cannot.
inline void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), std::streamsize(bytes.size()));
  ASSERT_TRUE(out.good()) << path;
}

/// The whole file at `path` ("" when it cannot be read).
inline std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// The JSON file at `rel` under OG_TEST_DATA_DIR (written by the make_test_data test); an empty
/// object and a test failure when it is missing.
inline nlohmann::json load_json(const std::string& rel) {
  const std::string dir = OG_TEST_DATA_DIR;
  std::ifstream f(dir + "/" + rel);
  if (!f) {
    ADD_FAILURE() << "missing " << dir << "/" << rel << " (the make_test_data test writes it)";
    return nlohmann::json::object();
  }
  return nlohmann::json::parse(f);
}

/// A JSON list of integers as voxel values.
inline std::vector<int16_t> values_of(const nlohmann::json& list) {
  std::vector<int16_t> v;
  for (const auto& x : list) v.push_back(int16_t(x.get<int>()));
  return v;
}

/// The IoError message `f` throws ("" and a test failure if it throws nothing or something else).
inline std::string io_error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const og::IoError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "threw something other than og::IoError: " << e.what();
    return "";
  }
  ADD_FAILURE() << "did not throw";
  return "";
}

/// The ArgumentError message `f` throws ("" and a test failure if it throws nothing or something else).
inline std::string argument_error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const og::ArgumentError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "threw something other than og::ArgumentError: " << e.what();
    return "";
  }
  ADD_FAILURE() << "did not throw";
  return "";
}

/// Runs `attempt` in a forked child process and returns what it returned ("threw: ..." when it
/// threw, "child failed" when the child did not exit cleanly). For tests of process-wide state:
/// resource limits, mount namespaces, dropped privileges.
inline std::string run_in_child(const std::function<std::string()>& attempt) {
  int fds[2];
  if (::pipe(fds) != 0) return "pipe failed";
  const pid_t child = ::fork();
  if (child < 0) return "fork failed";
  if (child == 0) {
    ::close(fds[0]);
    std::string result;
    try {
      result = attempt();
    } catch (const std::exception& e) {
      result = std::string("threw: ").append(e.what());
    }
    const char* p = result.data();
    size_t left = result.size();
    while (left > 0) {
      const ssize_t n = ::write(fds[1], p, left);
      if (n <= 0) break;
      p += n;
      left -= size_t(n);
    }
    ::_exit(0);
  }
  ::close(fds[1]);
  std::string result;
  char buf[512];
  for (ssize_t n; (n = ::read(fds[0], buf, sizeof buf)) > 0;) result.append(buf, size_t(n));
  ::close(fds[0]);
  int status = 0;
  if (::waitpid(child, &status, 0) != child || !WIFEXITED(status) || WEXITSTATUS(status) != 0) return "child failed";
  return result;
}

/// Runs `attempt` in a child process that has dropped root to nobody (uid/gid 65534) and returns
/// what it returned; "SKIP: ..." when the child cannot drop root, "child failed" when it did not
/// exit cleanly. For tests of permission errors, which root would not see.
inline std::string run_as_nobody(const std::function<std::string()>& attempt) {
  return run_in_child([&attempt] {
    if (::setgroups(0, nullptr) != 0 || ::setgid(65534) != 0 || ::setuid(65534) != 0 || ::geteuid() == 0)
      return std::string("SKIP: cannot drop to uid 65534 (").append(std::strerror(errno)).append(")");
    return attempt();
  });
}

}  // namespace og::test
