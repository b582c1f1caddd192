#pragma once
// orthoguide tracker-sim / track / guide: the simulated tracker, the live sample stream and the
// headless guide loop (docs/cli.md). The algorithms live in og_navigation.
namespace og::app {
/// `orthoguide tracker-sim --scenario FILE (--ndi-pty | --ndi-tcp PORT | --igtl PORT) [--seconds S]`.
int cmd_tracker_sim(int argc, char** argv);
/// `orthoguide track --source SPEC [--tool NAME[=FILE.rom] ...] [--frames N | --seconds S] [--record FILE] [--json] [--fast]`.
int cmd_track(int argc, char** argv);
/// `orthoguide guide --plan P --registration R --source SPEC --head T --maxilla T ... --json`.
int cmd_guide(int argc, char** argv);
}  // namespace og::app
