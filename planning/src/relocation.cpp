// Bone relocation: the anatomical frame, plain and landmark-driven rotations (thesis eq. (1)-(5)
// generalised to 3D; derivation in docs/relocation.md), the plan table and the comparison with it.
#include "planning/relocation.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <numbers>
#include <string_view>
#include <system_error>

#include "engine/frames.h"
#include "engine/error.h"
#include "engine/file_io.h"
#include "planning/landmarks.h"
#include "text_fields.h"

namespace og::plan {

using text::in_quotes;
using text::lower;
using text::parse_finite_double;
using text::split;
using text::trim;

namespace {

/// Below this distance from the rotation axis the target cannot drive a rotation.
constexpr double kMinRadius_mm = 1e-6;

// ---- message helpers -------------------------------------------------------------------------------

/// The pieces joined (avoids GCC 12's false -Wrestrict on "literal" + std::string&&).
std::string cat(std::initializer_list<std::string_view> parts) {
  std::string out;
  for (std::string_view p : parts) out.append(p);
  return out;
}

/// `v` with `decimals` decimals; a sign always when `sign` is set.
std::string fixed(double v, int decimals, bool sign = false) {
  std::array<char, 64> buf{};
  std::snprintf(buf.data(), buf.size(), sign ? "%+.*f" : "%.*f", decimals, v);
  return buf.data();
}

/// Shortest text that reads back as exactly `v`.
std::string exact(double v) {
  std::array<char, 32> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return std::string(buf.data(), r.ptr);
}

std::string vec_text(const Eigen::Vector3d& v) {
  return std::string("(").append(exact(v.x())).append(", ").append(exact(v.y())).append(", ").append(exact(v.z())).append(")");
}

/// "z", "-x" for (anti)parallel to a frame axis, else the unit vector written out.
std::string direction_text(const Eigen::Vector3d& unit) {
  static const std::array<const char*, 3> kNames = {"x", "y", "z"};
  for (int k = 0; k < 3; ++k) {
    if (unit[k] > 1 - 1e-9) return kNames[size_t(k)];
    if (unit[k] < -1 + 1e-9) return std::string("-").append(kNames[size_t(k)]);
  }
  return std::string("direction (").append(fixed(unit.x(), 3)).append(", ").append(fixed(unit.y(), 3)).append(", ")
      .append(fixed(unit.z(), 3)).append(")");
}


// ---- CSV helpers -----------------------------------------------------------------------------------

void require_finite(const Eigen::Vector3d& v, const char* what) {
  if (!v.allFinite())
    throw ArgumentError(cat({"landmark-driven rotation: ", what, " ", vec_text(v), " is not finite"}));
}

}  // namespace

// ---- axes and the anatomical frame -----------------------------------------------------------------

Eigen::Vector3d axis_vector(Axis axis) {
  switch (axis) {
    case Axis::X: return Eigen::Vector3d::UnitX();
    case Axis::Y: return Eigen::Vector3d::UnitY();
    case Axis::Z: return Eigen::Vector3d::UnitZ();
  }
  throw ArgumentError("axis_vector: unknown axis");
}

Axis rotation_axis(RotationKind kind) {
  switch (kind) {
    case RotationKind::Roll: return Axis::Y;
    case RotationKind::Pitch: return Axis::X;
    case RotationKind::Yaw: return Axis::Z;
  }
  throw ArgumentError("rotation_axis: unknown rotation");
}

Axis default_displacement_axis(RotationKind kind) {
  switch (kind) {
    case RotationKind::Roll: return Axis::Z;
    case RotationKind::Pitch: return Axis::Z;
    case RotationKind::Yaw: return Axis::X;
  }
  throw ArgumentError("default_displacement_axis: unknown rotation");
}

const char* axis_word(Axis axis) {
  switch (axis) {
    case Axis::X: return "x";
    case Axis::Y: return "y";
    case Axis::Z: return "z";
  }
  return "?";
}

const char* rotation_word(RotationKind k) {
  switch (k) {
    case RotationKind::Roll: return "roll";
    case RotationKind::Pitch: return "pitch";
    case RotationKind::Yaw: return "yaw";
  }
  return "?";
}

AnatomicalFrame ct_anatomical_frame() {
  AnatomicalFrame f;
  f.T_anat_ct = Eigen::Isometry3d::Identity();
  f.T_anat_ct.linear() = R_anat_lps();
  f.source = "ct";
  return f;
}

Eigen::Isometry3d move_in_ct(const AnatomicalFrame& frame, const Eigen::Isometry3d& T_move_anat) {
  return frame.T_anat_ct.inverse(Eigen::Isometry) * T_move_anat * frame.T_anat_ct;
}

// ---- rotations -------------------------------------------------------------------------------------

Eigen::Isometry3d rotation_about(const Eigen::Vector3d& center, const Eigen::Vector3d& axis, double angle_deg) {
  if (!center.allFinite()) throw ArgumentError(cat({"rotation: the centre ", vec_text(center), " is not finite"}));
  if (!std::isfinite(angle_deg)) throw ArgumentError(cat({"rotation: the angle ", exact(angle_deg), " deg is not finite"}));
  const double n = axis.norm();
  if (!std::isfinite(n) || n < 1e-12)
    throw ArgumentError(cat({"rotation: the axis ", vec_text(axis), " has no direction (zero or not finite)"}));
  const Eigen::Matrix3d rot = Eigen::AngleAxisd(angle_deg / kDegPerRad, axis / n).toRotationMatrix();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = rot;
  T.translation() = center - rot * center;
  return T;
}

LandmarkRotation landmark_driven_rotation(const Eigen::Vector3d& R, const Eigen::Vector3d& T, const Eigen::Vector3d& a,
                                          const Eigen::Vector3d& d, double D_mm) {
  require_finite(R, "the rotation centre");
  require_finite(T, "the rotation target");
  require_finite(a, "the rotation axis");
  require_finite(d, "the displacement direction");
  if (!std::isfinite(D_mm))
    throw ArgumentError(cat({"landmark-driven rotation: the displacement ", exact(D_mm), " mm is not finite"}));
  if (a.norm() < 1e-12) throw ArgumentError("landmark-driven rotation: the rotation axis is zero");
  if (d.norm() < 1e-12) throw ArgumentError("landmark-driven rotation: the displacement direction is zero");

  const Eigen::Vector3d a_unit = a.normalized();
  const Eigen::Vector3d d_perp = d - d.dot(a_unit) * a_unit;
  if (d_perp.norm() < 1e-9 * d.norm())
    throw ArgumentError(cat({"landmark-driven rotation: the displacement is along ", direction_text(d.normalized()),
                             ", the rotation axis itself: turning about an axis cannot move a point along it"}));
  const Eigen::Vector3d d_unit = d_perp.normalized();
  // (w, d, a) is a right-handed orthonormal basis: w x d = (d x a) x d = a.
  const Eigen::Vector3d w_unit = d_unit.cross(a_unit).normalized();

  const Eigen::Vector3d r = T - R;
  const Eigen::Vector3d v = r - r.dot(a_unit) * a_unit;  // T's offset from the rotation axis
  const double l = v.norm();                             // eq. (1), generalised
  const std::string along = direction_text(d_unit);
  if (l < kMinRadius_mm)
    throw ArgumentError(cat({"landmark-driven rotation: the rotation target lies on the rotation axis through the "
                             "rotation centre (", fixed(l, 6), " mm from it), so turning does not move it; choose a "
                             "target away from the axis"}));
  const double h = v.dot(d_unit);    // D_t: the target's height along d above the axis
  const double side = v.dot(w_unit);  // the target's offset along w (the thesis's T_x, up to sign)
  const double h2 = h + D_mm;
  if (std::abs(h2) > l * (1 + 1e-12)) {
    // The reachable range of D: the d-component of a point on the circle of radius l is in [-l, l].
    const double lo = -l - h, hi = l - h;
    int dec = 1;
    while (dec < 6 && (fixed(D_mm, dec, true) == fixed(lo, dec, true) || fixed(D_mm, dec, true) == fixed(hi, dec, true)))
      ++dec;
    throw ArgumentError(cat({"landmark-driven rotation: the rotation target is ", fixed(l, dec),
                             " mm from the rotation axis (at ", fixed(h, dec, true), " mm along ", along,
                             " from it), so turning cannot move it ", fixed(D_mm, dec, true), " mm along ", along,
                             ": it can move between ", fixed(lo, dec, true), " and ", fixed(hi, dec, true), " mm"}));
  }
  const double s1 = std::clamp(h / l, -1.0, 1.0);
  const double s2 = std::clamp(h2 / l, -1.0, 1.0);
  const double theta1 = std::asin(s1);  // eq. (2)
  const double theta2 = std::asin(s2);  // eq. (3)
  // eq. (4). In the right-handed (w, d) plane the target sits at angle phi from w with sin(phi) = s1.
  // asin gives phi when the target is on the +w side; on the -w side phi = pi - asin(s1), and the
  // branch that keeps T on its side (the smaller turn) is pi - asin(s2): the turn changes sign.
  const double sign = side >= 0 ? 1.0 : -1.0;
  const double theta = sign * (theta2 - theta1);

  LandmarkRotation out;
  out.angle_deg = theta * kDegPerRad;
  out.theta1_deg = theta1 * kDegPerRad;
  out.theta2_deg = theta2 * kDegPerRad;
  out.radius_mm = l;
  out.displacement_unit = d_unit;
  out.compensation_unit = w_unit;
  const Eigen::Matrix3d rot = Eigen::AngleAxisd(theta, a_unit).toRotationMatrix();
  const Eigen::Vector3d G = T + D_mm * d_unit;
  const Eigen::Vector3d t = R + rot * r;  // where the turn alone takes T
  out.compensation_mm = G - t;            // eq. (5): along w only (docs/relocation.md)
  out.T_move = Eigen::Isometry3d::Identity();
  out.T_move.linear() = rot;
  out.T_move.translation() = R - rot * R + out.compensation_mm;
  return out;
}

// ---- the plan table --------------------------------------------------------------------------------

std::vector<PlannedMovement> parse_plan_table(const std::string& text_in, const std::string& path_for_errors) {
  std::string_view text = text_in;
  constexpr std::string_view kBom = "\xEF\xBB\xBF";
  if (text.substr(0, kBom.size()) == kBom) text.remove_prefix(kBom.size());

  static const std::array<const char*, 4> kColumns = {"landmark", "dx", "dy", "dz"};
  std::array<size_t, 4> column{};  // index of each of kColumns in a row
  size_t field_count = 0;          // 0 until the header is read
  std::vector<PlannedMovement> rows;
  std::vector<size_t> row_line;
  size_t line_no = 0;
  for (std::string_view line : split(text, '\n')) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const std::string_view content = trim(line);
    if (content.empty() || content.front() == '#') continue;
    const std::string at = cat({"line ", std::to_string(line_no)});
    std::vector<std::string_view> fields = split(content, ',');
    for (auto& f : fields) f = trim(f);

    if (field_count == 0) {
      std::array<bool, 4> seen{};
      for (size_t i = 0; i < fields.size(); ++i) {
        const std::string name = lower(fields[i]);
        for (size_t k = 0; k < kColumns.size(); ++k) {
          if (name != kColumns[k]) continue;
          if (seen[k])
            throw IoError(path_for_errors, at + ": the header names column '" + kColumns[k] + "' twice");
          seen[k] = true;
          column[k] = i;
        }
      }
      std::string missing;
      for (size_t k = 0; k < kColumns.size(); ++k)
        if (!seen[k]) missing.append(missing.empty() ? "" : ", ").append(kColumns[k]);
      if (!missing.empty())
        throw IoError(path_for_errors, at + ": the header " + in_quotes(content) + " lacks the column(s) " + missing +
                                           " (expected 'landmark,dx,dy,dz' in any order)");
      field_count = fields.size();
      continue;
    }

    if (fields.size() != field_count)
      throw IoError(path_for_errors, at + ": expected " + std::to_string(field_count) + " fields as in the header, got " +
                                         std::to_string(fields.size()));
    PlannedMovement row;
    row.name = std::string(fields[column[0]]);
    if (const std::string problem = landmark_name_problem(row.name); !problem.empty())
      throw IoError(path_for_errors, at + ", field landmark: " + in_quotes(row.name) + " " + problem);
    for (int k = 0; k < 3; ++k) {
      const std::string_view tok = fields[column[size_t(k) + 1]];
      if (!parse_finite_double(tok, row.delta_anat_mm[k]))
        throw IoError(path_for_errors, at + ", field " + kColumns[size_t(k) + 1] + ": " + in_quotes(tok) +
                                           " is not a finite number (mm)");
    }
    for (size_t i = 0; i < rows.size(); ++i)
      if (rows[i].name == row.name)
        throw IoError(path_for_errors, at + ": landmark " + in_quotes(row.name) + " already has a row (line " +
                                           std::to_string(row_line[i]) + ")");
    rows.push_back(std::move(row));
    row_line.push_back(line_no);
  }
  if (field_count == 0)
    throw IoError(path_for_errors, "no header line 'landmark,dx,dy,dz' (the file holds no table)");
  return rows;
}

std::vector<PlannedMovement> read_plan_table(const std::string& path) {
  return parse_plan_table(read_whole_file(path), path);
}

// ---- comparison ------------------------------------------------------------------------------------

std::vector<MovementDeviation> compare_movements(const std::vector<LandmarkMovement>& movements,
                                                 const std::vector<PlannedMovement>& table, double tolerance_mm) {
  if (!std::isfinite(tolerance_mm) || tolerance_mm < 0)
    throw ArgumentError(cat({"plan comparison: the tolerance ", exact(tolerance_mm), " mm must be a finite number >= 0"}));
  for (size_t i = 0; i < table.size(); ++i)
    for (size_t j = i + 1; j < table.size(); ++j)
      if (table[i].name == table[j].name)
        throw ArgumentError(cat({"plan comparison: the plan table has two rows for landmark ", in_quotes(table[i].name)}));
  for (size_t i = 0; i < movements.size(); ++i)
    for (size_t j = i + 1; j < movements.size(); ++j)
      if (movements[i].name == movements[j].name)
        throw ArgumentError(cat({"plan comparison: landmark ", in_quotes(movements[i].name), " is listed twice"}));

  std::vector<MovementDeviation> out;
  std::vector<bool> used(table.size(), false);
  for (const LandmarkMovement& m : movements) {
    MovementDeviation dev;
    dev.name = m.name;
    dev.present = true;
    dev.actual_mm = m.delta_anat_mm;
    for (size_t i = 0; i < table.size(); ++i) {
      if (table[i].name != m.name) continue;
      used[i] = true;
      dev.planned = true;
      dev.planned_mm = table[i].delta_anat_mm;
      dev.deviation_mm = dev.actual_mm - dev.planned_mm;
      dev.deviation_3d_mm = dev.deviation_mm.norm();
      // Written so that a NaN counts as over the tolerance.
      dev.over_tolerance = !(dev.deviation_mm.cwiseAbs().maxCoeff() <= tolerance_mm) || !dev.deviation_mm.allFinite();
    }
    out.push_back(dev);
  }
  for (size_t i = 0; i < table.size(); ++i) {
    if (used[i]) continue;
    MovementDeviation dev;
    dev.name = table[i].name;
    dev.planned = true;
    dev.present = false;
    dev.planned_mm = table[i].delta_anat_mm;
    out.push_back(dev);
  }
  return out;
}

}  // namespace og::plan
