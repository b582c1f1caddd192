#pragma once
// Internal to og_engine: the pieces of the DICOM reader (docs/bad-input.md, "DICOM"), one concern a
// file: dicom_structure.cpp (the structure walk that refuses what would make GDCM abort, before
// GDCM sees a file), dicom_series.cpp (scanning a folder, grouping its series),
// dicom_pixels.cpp (decoding and rescaling the pixels), dicom_reader.cpp (the geometry of the
// slices, the volume, and the reader process around it all).
#include <gdcmDataElement.h>
#include <gdcmDataSet.h>
#include <gdcmDirectory.h>
#include <gdcmFile.h>
#include <gdcmFileMetaInformation.h>
#include <gdcmImage.h>
#include <gdcmImageReader.h>
#include <gdcmItem.h>
#include <gdcmPhotometricInterpretation.h>
#include <gdcmPixelFormat.h>
#include <gdcmScanner.h>
#include <gdcmSequenceOfItems.h>
#include <gdcmTag.h>
#include <gdcmTrace.h>
#include <gdcmTransferSyntax.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <numbers>
#include <optional>
#include <sstream>
#include <type_traits>
#include <utility>

#include "engine/frames.h"
#include "engine/error.h"
#include "engine/isolated.h"
#include "engine/parallel.h"
#include "engine/volume_io.h"

namespace og::dicom {

namespace fs = std::filesystem;

// Tags the scanner collects (all before the pixel data, so scanning stops early).
inline const gdcm::Tag kCharacterSet(0x0008, 0x0005);
inline const gdcm::Tag kSopClass(0x0008, 0x0016);
inline const gdcm::Tag kModality(0x0008, 0x0060);
inline const gdcm::Tag kSeriesDescription(0x0008, 0x103e);
inline const gdcm::Tag kPatientName(0x0010, 0x0010);
inline const gdcm::Tag kPatientId(0x0010, 0x0020);
inline const gdcm::Tag kSliceThickness(0x0018, 0x0050);
inline const gdcm::Tag kSpacingBetweenSlices(0x0018, 0x0088);
inline const gdcm::Tag kSeriesUid(0x0020, 0x000e);
inline const gdcm::Tag kSeriesNumber(0x0020, 0x0011);
inline const gdcm::Tag kInstanceNumber(0x0020, 0x0013);
inline const gdcm::Tag kImagePosition(0x0020, 0x0032);
inline const gdcm::Tag kImageOrientation(0x0020, 0x0037);
inline const gdcm::Tag kSamplesPerPixel(0x0028, 0x0002);
inline const gdcm::Tag kPhotometric(0x0028, 0x0004);
inline const gdcm::Tag kNumberOfFrames(0x0028, 0x0008);
inline const gdcm::Tag kRows(0x0028, 0x0010);
inline const gdcm::Tag kColumns(0x0028, 0x0011);
inline const gdcm::Tag kPixelSpacing(0x0028, 0x0030);
inline const gdcm::Tag kRescaleIntercept(0x0028, 0x1052);
inline const gdcm::Tag kRescaleSlope(0x0028, 0x1053);
// Enhanced multi-frame functional groups.
inline const gdcm::Tag kSharedGroups(0x5200, 0x9229);
inline const gdcm::Tag kPerFrameGroups(0x5200, 0x9230);
inline const gdcm::Tag kPixelMeasures(0x0028, 0x9110);
inline const gdcm::Tag kPlanePosition(0x0020, 0x9113);
inline const gdcm::Tag kPlaneOrientation(0x0020, 0x9116);
inline const gdcm::Tag kPixelValueTransformation(0x0028, 0x9145);

inline std::string trim(std::string_view s) {
  size_t b = 0, e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\0' || s[b] == '\t' || s[b] == '\r' || s[b] == '\n')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\0' || s[e - 1] == '\t' || s[e - 1] == '\r' || s[e - 1] == '\n')) --e;
  return std::string(s.substr(b, e - b));
}

/// Parses a backslash-separated list of decimal numbers (DS / IS), locale-independently.
inline std::vector<double> parse_numbers(std::string_view s) {
  std::vector<double> out;
  size_t pos = 0;
  while (pos <= s.size()) {
    size_t end = s.find('\\', pos);
    if (end == std::string_view::npos) end = s.size();
    const std::string item = trim(s.substr(pos, end - pos));
    if (!item.empty()) {
      const char* first = item.c_str();
      if (*first == '+') ++first;
      double v = 0.0;
      auto [ptr, ec] = std::from_chars(first, item.c_str() + item.size(), v);
      if (ec != std::errc() || ptr != item.c_str() + item.size() || !std::isfinite(v)) return {};
      out.push_back(v);
    } else {
      return {};
    }
    pos = end + 1;
  }
  return out;
}

inline std::optional<double> parse_number(std::string_view s) {
  auto v = parse_numbers(s);
  if (v.size() != 1) return std::nullopt;
  return v[0];
}

inline std::string fmt(double v, int precision = 3) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(precision) << v;
  return s.str();
}

/// A text value as UTF-8: Latin-1 (ISO_IR 100, the common one) is converted; in other character
/// sets, bytes that do not form valid UTF-8 become '?', so the text is always safe to print or
/// put into JSON.
inline std::string to_utf8(const std::string& raw, const std::string& charset) {
  std::string out;
  const bool latin1 = charset.find("ISO_IR 100") != std::string::npos || charset.find("ISO 2022 IR 100") != std::string::npos;
  for (size_t i = 0; i < raw.size();) {
    const auto c = static_cast<unsigned char>(raw[i]);
    if (c < 0x80) {
      out += char(c);
      ++i;
      continue;
    }
    if (latin1) {
      out += char(0xc0 | (c >> 6));
      out += char(0x80 | (c & 0x3f));
      ++i;
      continue;
    }
    const size_t len = (c & 0xe0) == 0xc0 ? 2 : (c & 0xf0) == 0xe0 ? 3 : (c & 0xf8) == 0xf0 ? 4 : 0;
    bool ok = len > 0 && i + len <= raw.size();
    for (size_t k = 1; ok && k < len; ++k) ok = (static_cast<unsigned char>(raw[i + k]) & 0xc0) == 0x80;
    if (ok) {
      out.append(raw, i, len);
      i += len;
    } else {
      out += '?';
      ++i;
    }
  }
  return out;
}

/// `file` relative to `root` when it lies below it (for messages), else `file` itself.
inline std::string display_name(const std::string& file, const std::string& root) {
  if (root.empty()) return file;
  const fs::path rel = fs::path(file).lexically_relative(fs::path(root));
  if (rel.empty() || rel.native().rfind("..", 0) == 0) return file;
  return rel.string();
}

/// Makes GDCM quiet: we report problems ourselves, as IoError.
inline void silence_gdcm() {
  static std::once_flag once;
  std::call_once(once, [] {
    gdcm::Trace::WarningOff();
    gdcm::Trace::ErrorOff();
    gdcm::Trace::DebugOff();
  });
}

// --------------------------------------------------------------------------------------------
// Structure check. Debian's GDCM is built with assertions, and some of them fire (abort the
// process) on files cut short inside their data set. So before GDCM sees a Part 10 file, we walk
// its element structure (tags and lengths only) and refuse it when it ends inside an element.

enum class Structure { kNotDicom, kComplete, kDirectory, kTruncated, kCorrupt };

/// Walks `file`'s element structure (tags and lengths only); `problem` says what is wrong.
Structure check_structure(const std::string& file, std::string& problem);
/// The files below `path` (recursively), or `path` itself when it is a file, sorted.
std::vector<std::string> collect_files(const std::string& path, bool& is_folder);

// --------------------------------------------------------------------------------------------
// Scanning

struct Scan {
  gdcm::Scanner scanner;
  std::vector<std::string> images;  // files that parsed and have Rows and Columns

  std::string value(const std::string& file, const gdcm::Tag& t) const {
    const char* v = scanner.GetValue(file.c_str(), t);
    return v ? trim(v) : std::string();
  }
  /// A text value (names, descriptions) in UTF-8.
  std::string text(const std::string& file, const gdcm::Tag& t) const {
    return to_utf8(value(file, t), value(file, kCharacterSet));
  }
  bool has(const std::string& file, const gdcm::Tag& t) const {
    return scanner.GetValue(file.c_str(), t) != nullptr;
  }
};

/// Scans `files`; a file that looks like DICOM but does not parse is an error naming it.
std::unique_ptr<Scan> scan_files(const std::string& path, const std::vector<std::string>& files, bool is_folder);
/// The series of a scan, in series-number order; files_of gets each series' files.
std::vector<DicomSeriesInfo> group_series(const Scan& scan, std::map<std::string, std::vector<std::string>>& files_of);
/// "UID (N images, CT, "description"); ..." for messages.
std::string describe_series(const std::vector<DicomSeriesInfo>& series);

// --------------------------------------------------------------------------------------------
// Pixels

/// A decoded DICOM image (all its frames).
struct Pixels {
  std::vector<char> buffer;
  gdcm::PixelFormat format;
  unsigned dims[3] = {0, 0, 0};  // columns, rows, frames
  std::string photometric;
  // GDCM's own idea of the geometry (used for multi-frame files without functional groups).
  double origin[3] = {0, 0, 0};
  double spacing[3] = {1, 1, 1};
  double cosines[6] = {1, 0, 0, 0, 1, 0};
  double slope = 1.0, intercept = 0.0;
  gdcm::DataSet dataset;  // kept for multi-frame files only
};

/// Decodes `file`'s pixels (every frame); keep_dataset keeps the data set (multi-frame files).
Pixels load_pixels(const std::string& file, bool keep_dataset);
/// Converts one frame of `px` into `out` (n values) as round(stored * slope + intercept).
void convert_frame(const Pixels& px, size_t frame, double slope, double intercept, int16_t* out, const std::string& file);

}  // namespace og::dicom
