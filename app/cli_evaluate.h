#pragma once
// orthoguide evaluate guide [--seed N] [--out DIR] [--json]
namespace og::app {
/// Runs `orthoguide evaluate guide ...` (argv[1] == "evaluate"); returns the exit code, throws UsageError / IoError.
int cmd_evaluate(int argc, char** argv);
}  // namespace og::app
