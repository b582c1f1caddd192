#pragma once
// The sample demo: what `orthoguide` with no case opens. Each stage is the window's own action,
// carried out in order once the one before has finished, so what it shows is what a user doing
// the same would get:
//   1. Photo: an NHP photograph of the sample, made by `orthoguide nhp simulate` (a child process)
//      into the cache at the first run: the sample CT with 10 ceramic markers burnt in
//      (ct_markers.nii.gz), the photograph of its face through the thesis's camera with the head
//      turned (roll 2, pitch -6, yaw 3 degrees), and the truth (truth.json).
//   2. Case: that CT opened as the case.
//   3. Plan: the Le Fort I sample plan (assets/plans/lefort1_sample.ogplan) replayed.
//   4. NHP: the photograph loaded, its markers found (photo and CT), solved, applied to the case.
//   5. Navigate: a simulated NDI tracker started in this process (nav::ScenarioRunner on a loopback
//      TCP port, speaking the NDI Combined API; the practice scenario assets/scenarios/
//      practice-body.json), connected, the current plan used, the registration body registered
//      with its file, both captures held still: live guidance numbers.
// Every screen says DEMO - SIMULATED TRACKER while it runs (Session::demo()). Opening another case
// ends it and stops its simulator: a real case never has one. Nothing of the demo is remembered
// (no autosave, no recent case, no Navigate settings, no session recording).
#include <atomic>
#include <chrono>
#include <functional>
#include <future>
#include <memory>
#include <string>

namespace og::nav {
class ScenarioRunner;
}

namespace og::app {

class Session;

struct DemoOptions {
  std::string sample_volume;    ///< the sample CT (og::sample_case_path())
  std::string cache_folder;     ///< the photograph's folder (made when missing): <cache>/demo/nhp-sample
  std::string orthoguide_exe;   ///< the executable that runs `nhp simulate` (og::self_executable())
  std::string asset_dir;        ///< assets/ (plans/lefort1_sample.ogplan, scenarios/practice-*)
  /// The tracker scenario ("": asset_dir/scenarios/practice-body.json).
  std::string scenario;
  /// Told each stage as it starts, and the outcome (the window prints them: a log of the run).
  std::function<void(const std::string&)> log;
};

/// The defaults: the sample, og::cache_dir()/demo/nhp-sample, this executable, the built-in assets.
DemoOptions default_demo_options();

enum class DemoStage : int { Photo, Case, Plan, Nhp, Navigate, Ready, Failed };
/// "making the NHP photograph", ..., "ready", "failed".
const char* demo_stage_text(DemoStage stage);

class Demo {
 public:
  explicit Demo(DemoOptions options);
  ~Demo();
  Demo(const Demo&) = delete;
  Demo& operator=(const Demo&) = delete;

  /// Once a frame (Session::frame): starts the next action when the last one has finished.
  void tick(Session& session);
  DemoStage stage() const { return stage_; }
  bool ready() const { return stage_ == DemoStage::Ready; }
  bool failed() const { return stage_ == DemoStage::Failed; }
  /// What it is doing, or why it stopped.
  const std::string& message() const { return message_; }
  /// The CT the demo opened as its case (the sample with markers).
  std::string case_path() const;
  /// The simulated tracker's --source ("" before stage Navigate).
  std::string tracker_source() const;
  /// One sentence for the screens: what is simulated, and that nothing is saved.
  std::string what_is_simulated() const;
  const DemoOptions& options() const { return o_; }

 private:
  void fail(const std::string& why);
  /// A cached photograph that does not read is made again, once (false: it was already).
  bool remake(const std::string& why);
  bool timed_out(double seconds);
  void next(DemoStage s);

  DemoOptions o_;
  DemoStage stage_ = DemoStage::Photo;
  int sub_ = 0;  // the action within the stage
  bool remade_ = false;  // the cached photograph was made again after it did not read
  std::chrono::steady_clock::time_point since_;
  std::string message_;
  std::future<std::string> photo_job_;  // "" or why it failed
  std::atomic<bool> cancel_{false};
  std::unique_ptr<nav::ScenarioRunner> tracker_;
};

}  // namespace og::app
