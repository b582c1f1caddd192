// Plan mode's controller, its file work: landmark files, the imported meshes, the plan file and
// the autosave. Each runs through the I/O runner (the window's background I/O thread) and comes
// back as a closure the UI thread runs; a result for a case no longer open is dropped.
#include <algorithm>
#include <cstdint>
#include <ctime>
#include <filesystem>
#include <sys/stat.h>

#include "engine/file_io.h"
#include "engine/paths.h"
#include "plan_controller.h"
#include "planning/landmarks.h"
#include "planning/plan_history.h"

namespace og::app {
namespace {

/// A file's modification time in ns since the epoch; nullopt when it does not exist.
std::optional<std::int64_t> mtime_ns(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return std::nullopt;
  return std::int64_t(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
}

// A regular file at `path`, made absolute (so that the saved plan finds it from wherever it is
// replayed); nullopt when there is none. Runs on the I/O thread.
std::optional<std::string> absolute_file(const std::string& path) {
  std::error_code ec;
  if (path.empty() || !std::filesystem::is_regular_file(path, ec)) return std::nullopt;
  return std::filesystem::absolute(path, ec).lexically_normal().string();
}

}  // namespace

// ---- Landmark files and imported meshes ------------------------------------------------------

void PlanController::import_landmarks(const PlanContext& c) {
  const std::uint64_t gen = case_generation_;
  io_([this, path = p_.landmarks_path, c, gen]() -> std::function<void()> {
    const auto abs = absolute_file(path);
    return [this, path, abs, c, gen] {
      if (gen != case_generation_) return;
      if (!abs) p_.message = std::string("No landmark file at '").append(path).append("'.");
      else push({plan::OpLandmarksImport{*abs}}, c);
    };
  });
}

void PlanController::export_landmarks() {
  if (!p_.result || p_.result->landmarks.empty()) {
    p_.message = "No landmarks to export.";
    return;
  }
  io_([this, path = p_.landmarks_path, landmarks = p_.result->landmarks]() -> std::function<void()> {
    std::string msg;
    try {
      plan::write_landmarks(path, landmarks);
      msg = std::string("Exported ").append(std::to_string(landmarks.size())).append(" landmarks to ").append(path);
    } catch (const std::exception& e) {
      msg = std::string("Not exported: ").append(e.what());
    }
    return [this, msg] { p_.message = msg; };
  });
}

void PlanController::import_segment(const PlanContext& c) {
  if (!segment_name_ok(p_.import_segment)) return;
  if (p_.result)
    for (const auto& o : p_.result->segments)
      if (o.name == p_.import_segment) {
        p_.message = "A segment is already named '" + p_.import_segment + "'.";
        return;
      }
  const std::uint64_t gen = case_generation_;
  io_([this, path = p_.import_path, segment = p_.import_segment, c, gen]() -> std::function<void()> {
    const auto abs = absolute_file(path);
    return [this, path, segment, abs, c, gen] {
      if (gen != case_generation_) return;
      if (!abs) p_.message = "No mesh file at '" + path + "'.";
      else push({plan::OpImport{segment, *abs}}, c);
    };
  });
}

// ---- The plan file ------------------------------------------------------------------------------

namespace {

// The operations as a file holds them: it names its CT, so that `plan run` replays it as it stands
// (the window's history starts from the open case, without a load line): the sample by its script
// word, a case by its absolute path.
std::vector<plan::Operation> with_load_line(std::vector<plan::Operation> ops, const std::string& case_path) {
  const bool has_load = std::any_of(ops.begin(), ops.end(), [](const plan::Operation& o) { return std::holds_alternative<plan::OpLoad>(o.op); });
  if (has_load || case_path.empty()) return ops;
  std::error_code ec;
  std::string where = case_path == sample_case_path() ? std::string("sample") : std::filesystem::absolute(case_path, ec).lexically_normal().string();
  if (ec) where = case_path;
  ops.insert(ops.begin(), plan::Operation{plan::OpLoad{where}, 0});
  return ops;
}

}  // namespace

void PlanController::save(const std::string& path, const PlanContext& c) {
  const std::vector<plan::Operation> applied = with_load_line({p_.ops.begin(), p_.ops.begin() + long(p_.applied)}, c.case_path);
  io_([this, path, applied, n = p_.applied, result = p_.result]() -> std::function<void()> {
    try {
      write_file_atomic(path, plan::to_script(applied));
      const std::string msg = "Saved " + std::to_string(n) + " operations to " + path;
      return [this, path, msg, result] {
        p_.script_path = path;  // the saved plan the autosave is compared with
        p_.message = msg;
        p_.saved_result = result;
      };
    } catch (const std::exception& e) {
      const std::string msg = std::string("Not saved: ") + e.what();
      return [this, msg] { p_.message = msg; };
    }
  });
}

void PlanController::export_case(const PlanContext& c) {
  if (!p_.result) {
    p_.message = "Nothing to export yet: open a case and plan first.";
    return;
  }
  if (p_.export_dir.empty()) {
    p_.message = "Type the folder to export into.";
    return;
  }
  // What `plan run` writes: the same files from the same result, its script with the load line.
  auto result = p_.result;
  auto copy = std::make_shared<plan::CaseResult>(*result);
  copy->operations = with_load_line(copy->operations, c.case_path);
  if (copy->volume_path.empty()) copy->volume_path = c.case_path;
  const std::string dir = p_.export_dir;
  io_([this, dir, copy, result]() -> std::function<void()> {
    try {
      plan::write_case(*copy, dir);
      std::error_code ec;
      const std::string where = std::filesystem::absolute(dir, ec).lexically_normal().string();
      const std::string msg = std::string("Exported the case to ").append(ec ? dir : where);
      return [this, msg, result] {
        p_.message = msg;
        p_.saved_result = result;
      };
    } catch (const std::exception& e) {
      const std::string msg = std::string("Not exported: ") + e.what();
      return [this, msg] { p_.message = msg; };
    }
  });
}

void PlanController::load(const std::string& path, const PlanContext& c) {
  const std::uint64_t gen = case_generation_;
  io_([this, path, c, gen]() -> std::function<void()> {
    try {
      auto ops = plan::parse_script(read_whole_file(path));
      // Relative files in the script (plan tables, meshes, landmark files) are the script's neighbours.
      const std::string base_dir = std::filesystem::absolute(path).parent_path().lexically_normal().string();
      // The CT the plan was made on, when it names one: a plan of another CT is loaded (files move)
      // but said to be so, because its coordinates are that CT's.
      std::string other_ct;
      for (const auto& o : ops)
        if (const auto* l = std::get_if<plan::OpLoad>(&o.op)) {
          std::filesystem::path named = volume_path_of(l->path);
          if (named.is_relative()) named = std::filesystem::path(base_dir) / named;
          std::error_code ec;
          if (!std::filesystem::equivalent(named, c.case_path, ec)) other_ct = l->path;
          break;
        }
      return [this, ops = std::move(ops), base_dir, path, c, gen, other_ct]() mutable {
        if (gen != case_generation_) return;
        // The NHP frame belongs to the case: a plan saved without one keeps the frame applied here.
        const auto is_frame = [](const plan::Operation& o) { return std::holds_alternative<plan::OpFrame>(o.op); };
        const auto applied_end = std::make_reverse_iterator(p_.ops.begin() + long(p_.applied));
        const auto kept = std::find_if(applied_end, p_.ops.rend(), is_frame);  // the last one in effect
        const bool keep_frame = kept != p_.ops.rend() && std::none_of(ops.begin(), ops.end(), is_frame);
        if (keep_frame) {
          plan::Operation frame = *kept;
          frame.line = 0;
          ops.push_back(std::move(frame));
        }
        p_.ops = std::move(ops);
        p_.applied = p_.ops.size();
        p_.base_dir = base_dir;
        p_.nudge_op = size_t(-1);
        p_.message = "Loaded " + std::filesystem::path(path).filename().string();
        if (keep_frame) p_.message += "; the NHP frame applied to this case is kept";
        if (!other_ct.empty())
          p_.message += ". It was made on '" + other_ct + "', not the open case: check that both are the same patient's CT";
        replay_note_ = p_.message;  // shown with the replay's outcome too
        replay(c);
      };
    } catch (const std::exception& e) {
      const std::string msg = std::string("Not loaded: ") + e.what();
      return [this, msg] { p_.message = msg; };
    }
  });
}

// ---- Autosave -----------------------------------------------------------------------------------

void PlanController::check_autosave(const PlanContext& c) {
  if (p_.autosave_checked || !c.volume) return;
  p_.autosave_checked = true;
  p_.autosave_path = c.autosave_dir.empty() ? "" : plan::autosave_file(c.autosave_dir, c.case_path);
  if (p_.autosave_path.empty()) return;
  autosave_check_pending_ = true;
  struct Found {
    std::optional<size_t> ops;
    std::string time, error;
  };
  const std::uint64_t gen = case_generation_;
  io_([this, path = p_.autosave_path, script = p_.script_path, gen]() -> std::function<void()> {
    Found f;
    const auto autosaved = mtime_ns(path);
    const auto saved = mtime_ns(script);
    if (autosaved && !(saved && *saved >= *autosaved)) {  // no saved plan newer than the autosave
      try {
        const plan::PlanHistory a = plan::read_plan_history(path);
        if (!a.ops.empty()) {
          f.ops = a.ops.size();
          const std::time_t t = std::time_t(*autosaved / 1000000000);
          std::tm tm{};
          localtime_r(&t, &tm);
          char when[32];
          std::strftime(when, sizeof when, "%Y-%m-%d %H:%M:%S", &tm);
          f.time = when;
        }
      } catch (const std::exception& e) {
        f.error = std::string("Autosave not readable: ").append(e.what());
      }
    }
    return [this, f, gen] {
      if (gen != case_generation_) return;
      autosave_check_pending_ = false;
      p_.recover_ops = f.ops;
      p_.recover_time = f.time;
      if (!f.error.empty()) p_.autosave_error = f.error;
      if (autosave_dirty_) {
        autosave_dirty_ = false;
        autosave();
      }
    };
  });
}

void PlanController::autosave() {
  // While the recovery is offered the old autosave is the only copy of that work: keep it.
  if (p_.autosave_path.empty() || p_.recover_ops) return;
  if (autosave_check_pending_) {  // not before the look for an autosave to offer has come back
    autosave_dirty_ = true;
    return;
  }
  const std::uint64_t gen = case_generation_;
  io_([this, path = p_.autosave_path, history = plan::PlanHistory{p_.ops, p_.applied, p_.base_dir}, gen]() -> std::function<void()> {
    std::string error;
    try {
      plan::write_plan_history(path, history);
    } catch (const std::exception& e) {
      error = std::string("Autosave failed: ").append(e.what());
    }
    return [this, error, gen] {
      if (gen == case_generation_) p_.autosave_error = error;
    };
  });
}

void PlanController::recover(const PlanContext& c) {
  if (!p_.recover_ops) return;
  const std::uint64_t gen = case_generation_;
  io_([this, path = p_.autosave_path, c, gen]() -> std::function<void()> {
    try {
      auto a = std::make_shared<plan::PlanHistory>(plan::read_plan_history(path));
      return [this, a, c, gen] {
        if (gen != case_generation_) return;
        p_.recover_ops.reset();
        p_.ops = std::move(a->ops);
        p_.applied = a->applied;
        p_.base_dir = a->base_dir;
        p_.nudge_op = size_t(-1);
        p_.message = std::string("Recovered ").append(std::to_string(p_.ops.size())).append(" operations (")
                         .append(std::to_string(p_.applied)).append(" applied) from the autosave of ").append(p_.recover_time);
        replay(c);
      };
    } catch (const std::exception& e) {
      const std::string msg = std::string("Not recovered: ").append(e.what());
      return [this, msg, gen] {
        if (gen != case_generation_) return;
        p_.recover_ops.reset();
        p_.message = msg;
      };
    }
  });
}

void PlanController::discard_autosave() {
  if (!p_.recover_ops) return;
  p_.recover_ops.reset();  // a change from now on is autosaved again (after the removal: one I/O thread, in order)
  io_([this, path = p_.autosave_path]() -> std::function<void()> {
    std::error_code ec;
    std::filesystem::remove(path, ec);
    const std::string msg = ec ? std::string("Autosave not removed: ").append(ec.message()) : "Discarded the unsaved plan";
    return [this, msg] { p_.message = msg; };
  });
}

}  // namespace og::app
