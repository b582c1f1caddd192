#pragma once
// orthoguide register --ct FID_CT.csv --tracker FID_TRK.csv [--exclude NAME] [--targets T.csv] [--json] [--out REG.json]
namespace og::app {
/// Runs `orthoguide register ...` (argv[1] == "register"); returns the exit code, throws UsageError / IoError.
int cmd_register(int argc, char** argv);
}  // namespace og::app
