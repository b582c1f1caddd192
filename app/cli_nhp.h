#pragma once
// orthoguide nhp <solve|simulate|evaluate> ...
namespace og::app {
/// Runs `orthoguide nhp ...` (argv[1] == "nhp"); returns the exit code, throws UsageError / IoError.
int cmd_nhp(int argc, char** argv);
}  // namespace og::app
