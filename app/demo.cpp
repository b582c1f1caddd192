#include "demo.h"

#include <unistd.h>

#include <algorithm>
#include <filesystem>

#include "engine/error.h"
#include "engine/paths.h"
#include "engine/process.h"
#include "navigation/scenario.h"
#include "session.h"

namespace og::app {
namespace {

namespace fs = std::filesystem;

// How long each stage may take before the demo gives up and says so (a 2-core machine, first run).
constexpr double kPhotoTimeoutS = 300;  // `nhp simulate`: a skin surface, a 3216 x 2136 render, a CT written
constexpr double kStageTimeoutS = 120;

// The photograph's parameters: a head turned the way a patient stands in front of a camera
// (roll 2, pitch -6, yaw 3 degrees), 10 markers of 4 mm (`nhp simulate`'s default diameter).
const std::vector<std::string> kSimulateArgs = {"nhp", "simulate", "--pose", "2,-6,3", "--markers", "10", "--seed", "7"};

bool photo_present(const std::string& folder) {
  std::error_code ec;
  return fs::is_regular_file(fs::path(folder) / "photo.png", ec) && fs::is_regular_file(fs::path(folder) / "ct_markers.nii.gz", ec) &&
         fs::is_regular_file(fs::path(folder) / "truth.json", ec);
}

// Runs `orthoguide nhp simulate` into a fresh folder beside `folder` and renames it into place
// (a run that is interrupted leaves no half-written folder to be taken for a whole one).
std::string make_photo(const DemoOptions& o, const std::atomic<bool>& cancel) {
  try {
    const fs::path final_dir(o.cache_folder);
    fs::create_directories(final_dir.parent_path());
    const fs::path tmp = final_dir.parent_path() / (final_dir.filename().string() + ".tmp-" + std::to_string(::getpid()));
    fs::remove_all(tmp);
    std::vector<std::string> argv{o.orthoguide_exe};
    argv.insert(argv.end(), kSimulateArgs.begin(), kSimulateArgs.end());
    argv.insert(argv.end(), {"--volume", o.sample_volume, "--out", tmp.string()});
    const ProcessResult r = run_process(argv, kPhotoTimeoutS, &cancel);
    if (!r.ok()) {
      fs::remove_all(tmp);
      std::string tail = r.output.substr(r.output.size() > 300 ? r.output.size() - 300 : 0);
      while (!tail.empty() && (tail.back() == '\n' || tail.back() == ' ')) tail.pop_back();
      return "'orthoguide nhp simulate' " + r.describe(kPhotoTimeoutS) + (tail.empty() ? "" : ": " + tail);
    }
    fs::remove_all(final_dir);
    fs::rename(tmp, final_dir);
    return "";
  } catch (const std::exception& e) {
    return e.what();
  }
}

}  // namespace

DemoOptions default_demo_options() {
  DemoOptions o;
  o.sample_volume = sample_case_path();
  o.cache_folder = cache_dir() + "/demo/nhp-sample";
  o.orthoguide_exe = self_executable();
  o.asset_dir = OG_ASSET_DIR;
  return o;
}

const char* demo_stage_text(DemoStage stage) {
  switch (stage) {
    case DemoStage::Photo: return "making an NHP photograph of the sample (first run only)";
    case DemoStage::Case: return "opening the sample CT with its NHP markers";
    case DemoStage::Plan: return "replaying the Le Fort I sample plan";
    case DemoStage::Nhp: return "solving the natural head position from the photograph";
    case DemoStage::Navigate: return "connecting to the simulated tracker, registering, capturing";
    case DemoStage::Ready: return "ready";
    case DemoStage::Failed: return "failed";
  }
  return "";
}

Demo::Demo(DemoOptions options) : o_(std::move(options)), since_(std::chrono::steady_clock::now()) {
  if (o_.scenario.empty()) o_.scenario = o_.asset_dir + "/scenarios/practice-body.json";
  message_ = std::string("Demo: ") + demo_stage_text(stage_);
  if (o_.log) o_.log(message_);
}

Demo::~Demo() {
  cancel_ = true;
  if (photo_job_.valid()) photo_job_.wait();
}

std::string Demo::case_path() const { return (fs::path(o_.cache_folder) / "ct_markers.nii.gz").string(); }

std::string Demo::tracker_source() const { return tracker_ ? tracker_->source_spec() : ""; }

std::string Demo::what_is_simulated() const {
  return "The sample CT with simulated NHP markers, a simulated photograph of it and a simulated NDI tracker (" +
         fs::path(o_.scenario).filename().string() + ") in this process. Nothing of the demo is saved.";
}

void Demo::fail(const std::string& why) {
  stage_ = DemoStage::Failed;
  message_ = "Demo stopped: " + why;
  tracker_.reset();
  if (o_.log) o_.log(message_);
}

bool Demo::remake(const std::string& why) {
  if (remade_) return false;
  remade_ = true;
  std::error_code ec;
  fs::remove_all(o_.cache_folder, ec);
  if (o_.log) o_.log("Demo: " + why + "; making it again");
  next(DemoStage::Photo);
  return true;
}

bool Demo::timed_out(double seconds) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since_).count() > seconds;
}

void Demo::next(DemoStage s) {
  stage_ = s;
  sub_ = 0;
  since_ = std::chrono::steady_clock::now();
  message_ = s == DemoStage::Ready ? "Demo ready: tracking " + tracker_source() + " (simulated)"
                                   : std::string("Demo: ") + demo_stage_text(s);
  if (o_.log) o_.log(message_);
}

void Demo::tick(Session& session) {
  if (stage_ == DemoStage::Ready || stage_ == DemoStage::Failed) return;
  if (stage_ != DemoStage::Photo && session.busy()) {
    if (timed_out(kStageTimeoutS)) fail(std::string(demo_stage_text(stage_)) + " took more than 2 minutes");
    return;
  }
  const std::string& case_error = session.state().case_data.error;
  switch (stage_) {
    case DemoStage::Photo:
      if (sub_ == 0) {
        if (photo_present(o_.cache_folder)) return next(DemoStage::Case);
        if (o_.orthoguide_exe.empty()) return fail("the orthoguide executable is not known, so no photograph can be made");
        photo_job_ = std::async(std::launch::async, [this] { return make_photo(o_, cancel_); });
        sub_ = 1;
        return;
      }
      if (photo_job_.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return;
      if (const std::string why = photo_job_.get(); !why.empty()) return fail("no NHP photograph: " + why);
      return next(DemoStage::Case);

    case DemoStage::Case:
      if (sub_ == 0) {
        session.open_case(case_path());
        sub_ = 1;
        return;
      }
      if (!case_error.empty() || session.state().case_data.path != case_path() || !session.state().case_data.bone) {
        // A cached CT that does not read (a disk that filled up, a file edited by hand) is made
        // again, once; then the error is said.
        const std::string why = case_error.empty() ? "the case did not open" : case_error;
        session.state().case_data.error.clear();
        if (!remake("the cached photograph's CT did not open (" + why + ")")) fail(why);
        return;
      }
      return next(DemoStage::Plan);

    case DemoStage::Plan: {
      PlanController& plan = session.plan();
      if (sub_ == 0) {
        session.plan_apply(plan_action::Load{o_.asset_dir + "/plans/lefort1_sample.ogplan"});
        sub_ = 1;
        return;
      }
      if (!plan.state().result) return fail("the sample plan did not replay: " + plan.state().message);
      return next(DemoStage::Nhp);
    }

    case DemoStage::Nhp: {
      const NhpState& n = session.nhp().state();
      switch (sub_++) {
        case 0: session.nhp_apply(nhp_action::LoadPhoto{(fs::path(o_.cache_folder) / "photo.png").string()}); return;
        case 1:
          if (!n.photo) {
            if (!remake("the cached photograph did not read (" + n.message + ")")) fail(n.message);
            return;
          }
          session.nhp_apply(nhp_action::Detect{});
          return;
        case 2: session.nhp_apply(nhp_action::Solve{}); return;
        case 3:
          if (!n.solution) return fail("the NHP solve: " + n.message);
          session.nhp_apply(nhp_action::ApplyToCase{});
          return;
        default: {
          const PlanState& p = session.plan().state();
          if (!p.result || p.result->frame.source != "nhp") return fail("the NHP frame was not applied: " + p.message);
          session.nhp().state().step = NhpStep::Apply;
          return next(DemoStage::Navigate);
        }
      }
    }

    case DemoStage::Navigate: {
      NavController& nav = session.nav();
      NavState& n = nav.state();
      if (sub_ == 0) {
        try {
          tracker_ = std::make_unique<nav::ScenarioRunner>(nav::read_scenario(o_.scenario), nav::ScenarioTransport::NdiTcp, 0);
          tracker_->start();
        } catch (const std::exception& e) {
          return fail(std::string("the simulated tracker did not start: ") + e.what());
        }
        // The demo's connection is not the user's: nothing of it is remembered or recorded.
        n.settings_path.clear();
        n.record_root.clear();
        n.source_text = tracker_->source_spec();
        // The scenario's tools, in the order the simulated tracker lists them (their names give the roles).
        n.tool_names_text.clear();
        for (const nav::SimTool& t : tracker_->scenario().tools) n.tool_names_text.append(n.tool_names_text.empty() ? "" : ", ").append(t.name);
        nav.connect();
        sub_ = 1;
        return;
      }
      if (sub_ == 1) {
        const bool all = n.tools.size() == 3 && std::all_of(n.tools.begin(), n.tools.end(), [](const nav::ToolRow& t) {
                           return t.status == nav::ToolStatus::Ok;
                         });
        if (!all) {
          if (timed_out(30)) fail("the simulated tracker's three tools were not seen within 30 s: " + n.message);
          return;
        }
        nav.apply(nav_action::UseCurrentPlan{}, session.plan().state().result.get());
        nav.register_body(o_.asset_dir + "/scenarios/practice-registration-body.json",
                          o_.asset_dir + "/scenarios/practice-ct-fiducials.csv");
        sub_ = 2;
        return;
      }
      if (sub_ == 2) {
        if (!n.guidance.registration()) return fail(n.message);
        if (!nav.capture_registration()) return fail(n.message);
        sub_ = 3;
        return;
      }
      if (sub_ == 3) {
        if (n.guidance.hold()) return;
        if (!n.guidance.registration_pose_captured()) return fail(n.message);
        if (!nav.capture_maxilla()) return fail(n.message);
        sub_ = 4;
        return;
      }
      if (n.guidance.hold()) return;
      if (!n.reading.valid()) {
        if (timed_out(30)) fail("no guidance reading: " + (n.not_tracking.empty() ? n.message : n.not_tracking));
        return;
      }
      n.step = NavStep::Guide;
      // Plan mode on its Moves step with the maxilla chosen: the moves that were replayed.
      PlanState& p = session.plan().state();
      p.step = PlanStep::Moves;
      for (size_t i = 0; p.result && i < p.result->segments.size(); ++i)
        if (p.result->segments[i].name == "maxilla") p.selected_segment = int(i);
      p.message = "DEMO: the Le Fort I sample plan replayed on the sample CT with simulated NHP markers.";
      return next(DemoStage::Ready);
    }

    case DemoStage::Ready:
    case DemoStage::Failed: return;
  }
}

}  // namespace og::app
