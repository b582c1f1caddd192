#pragma once
// orthoguide register --ct FID_CT.csv (--tracker FID_TRK.csv | --body BODY.json) [--exclude NAME] [--targets T.csv] [--json] [--out REG.json]
// orthoguide pivot --recording REC --tool NAME [--json] [--out TIP.json]
// orthoguide regbody --marker TOOL --probe TOOL --tip TIP.json --point NAME=REC.jsonl ... [--max-spread-mm 0.5] --out BODY.json [--json]
// orthoguide devices [--json] [--watch S]
namespace og::app {
/// Runs `orthoguide register ...` (argv[1] == "register"); returns the exit code, throws UsageError / IoError.
int cmd_register(int argc, char** argv);
/// Runs `orthoguide pivot ...`: pivot calibration of a tool from a recording; returns the exit code.
int cmd_pivot(int argc, char** argv);
/// Runs `orthoguide regbody ...`: measures the registration body's fiducials in its marker frame.
int cmd_regbody(int argc, char** argv);
/// Runs `orthoguide devices ...`: lists (or watches) the USB-serial tracker adapters.
int cmd_devices(int argc, char** argv);
}  // namespace og::app
