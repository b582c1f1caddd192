#pragma once
// Fiducial point lists of `orthoguide register`: "name,x,y,z" CSV files (mm, in the frame the file
// names: CT, tracker or target points), paired by name.
#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

namespace og::nav {

/// A named point from a fiducial CSV file, mm.
struct NamedPoint {
  std::string name;      ///< unique, non-empty
  Eigen::Vector3d p_mm;  ///< x, y, z as written
};

/// Parses "name,x,y,z" lines; blank lines and '#' comments skipped; an optional first line header
/// "name,x,y,z" (any case). Throws og::IoError(source_name, "line N: ...") on a wrong field count,
/// an empty name, a coordinate that is not a finite number, a name given twice, or no points.
std::vector<NamedPoint> parse_points_csv(std::string_view text, const std::string& source_name);
/// Reads and parses a fiducial CSV file (og::IoError when it cannot be read).
std::vector<NamedPoint> read_points_csv(const std::string& path);

}  // namespace og::nav
