#pragma once
// Running the real orthoguide binary from the CLI tests.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

namespace og::test {

struct CliResult {
  int code = -1;
  std::string out;  ///< stdout and stderr together
};

/// Runs `orthoguide <args>` (OG_CLI_PATH) and collects its exit code and output.
inline CliResult run_cli(const std::string& args) {
  const std::string cmd = std::string(OG_CLI_PATH) + " " + args + " 2>&1";
  CliResult r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

/// A path in the folder `folder` under the test temp dir (created).
inline std::string cli_tmp(const std::string& folder, const std::string& name) {
  const std::filesystem::path d = std::filesystem::path(::testing::TempDir()) / folder;
  std::filesystem::create_directories(d);
  return (d / name).string();
}

}  // namespace og::test
