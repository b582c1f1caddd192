#pragma once
// One reader and one writer of rigid transforms in JSON files (the navigation plan, the
// registration and chain-calibration files, tracker scenarios, `track --json`): 4 rows of 4
// numbers, row-major, the last row 0 0 0 1, the rotation proper (|R^T R - I| <= 1e-6 entrywise,
// det R > 0). The key that holds one names it T_to_from (T_to_from * p_from = p_to).
#include <Eigen/Geometry>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "engine/error.h"

namespace og {

/// The entrywise tolerance on R^T R - I of a rigid transform read from a file.
inline constexpr double kRigidTolerance = 1e-6;

/// Why `T` is not a finite rigid transform, or "" when it is: "has a number that is not finite",
/// "last row is not 0 0 0 1", "not a rotation (|R^T R - I| = 0.02)", "a reflection (det R < 0),
/// not a rotation".
std::string rigid_problem(const Eigen::Matrix4d& T);

/// What is wrong with a transform read from JSON and where, below the key that holds it: `where`
/// is "" (the whole value), "[2]" (a row) or "[2][1]" (an entry). what() is "<where>: <problem>".
class TransformJsonError : public ArgumentError {
 public:
  TransformJsonError(std::string where, std::string problem)
      : ArgumentError(where.empty() ? problem : std::string(where).append(": ").append(problem)),
        where_(std::move(where)),
        problem_(std::move(problem)) {}
  const std::string& where() const { return where_; }
  const std::string& problem() const { return problem_; }

 private:
  std::string where_, problem_;
};

/// Reads a rigid transform (header comment) from `v`, a nlohmann::json or ordered_json value.
/// Throws TransformJsonError: "expected 4 rows of 4 numbers", "[r]: expected a row of 4 numbers",
/// "[r][c]: expected a number (4 rows of 4 numbers)", "[r][c]: expected a finite number",
/// "not a rigid transform: <rigid_problem>".
template <class Json>
Eigen::Isometry3d rigid_from_json(const Json& v) {
  if (!v.is_array() || v.size() != 4) throw TransformJsonError("", "expected 4 rows of 4 numbers");
  Eigen::Matrix4d m;
  for (std::size_t r = 0; r < 4; ++r) {
    const std::string row = std::string("[").append(std::to_string(r)).append("]");
    if (!v[r].is_array() || v[r].size() != 4) throw TransformJsonError(row, "expected a row of 4 numbers");
    for (std::size_t c = 0; c < 4; ++c) {
      const std::string at = std::string(row).append("[").append(std::to_string(c)).append("]");
      if (!v[r][c].is_number()) throw TransformJsonError(at, "expected a number (4 rows of 4 numbers)");
      const double x = v[r][c].template get<double>();
      if (!std::isfinite(x)) throw TransformJsonError(at, "expected a finite number");
      m(static_cast<int>(r), static_cast<int>(c)) = x;
    }
  }
  if (const std::string p = rigid_problem(m); !p.empty()) throw TransformJsonError("", std::string("not a rigid transform: ").append(p));
  Eigen::Isometry3d T;
  T.matrix() = m;
  return T;
}

/// The JSON of a 4x4 matrix: 4 rows of 4 numbers (doubles, round-trip precision when dumped).
/// Throws og::ArgumentError when an entry is not finite (JSON cannot hold it).
template <class Json = nlohmann::json>
Json matrix_to_json(const Eigen::Matrix4d& m) {
  Json rows = Json::array();
  for (int r = 0; r < 4; ++r) {
    Json row = Json::array();
    for (int c = 0; c < 4; ++c) {
      if (!std::isfinite(m(r, c))) throw ArgumentError("matrix_to_json: an entry is not finite");
      row.push_back(m(r, c));
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

/// The JSON of a 3x3 matrix, row-major like every matrix in these files: 3 rows of 3 numbers.
template <class Json = nlohmann::json>
Json matrix3_to_json(const Eigen::Matrix3d& m) {
  Json rows = Json::array();
  for (int r = 0; r < 3; ++r) rows.push_back(Json::array({m(r, 0), m(r, 1), m(r, 2)}));
  return rows;
}

/// matrix_to_json of a rigid transform.
template <class Json = nlohmann::json>
Json rigid_to_json(const Eigen::Isometry3d& T) {
  return matrix_to_json<Json>(T.matrix());
}

}  // namespace og
