// DICOM series reader (through GDCM): finds the image files of a folder, groups them by series,
// orders the slices along their normal by Image Position (Patient), checks the geometry is a
// regular grid and converts the pixels (any transfer syntax GDCM decodes) to int16 after the
// modality rescale.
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

namespace og {
namespace {

namespace fs = std::filesystem;

// Tags the scanner collects (all before the pixel data, so scanning stops early).
const gdcm::Tag kCharacterSet(0x0008, 0x0005);
const gdcm::Tag kSopClass(0x0008, 0x0016);
const gdcm::Tag kModality(0x0008, 0x0060);
const gdcm::Tag kSeriesDescription(0x0008, 0x103e);
const gdcm::Tag kPatientName(0x0010, 0x0010);
const gdcm::Tag kPatientId(0x0010, 0x0020);
const gdcm::Tag kSliceThickness(0x0018, 0x0050);
const gdcm::Tag kSpacingBetweenSlices(0x0018, 0x0088);
const gdcm::Tag kSeriesUid(0x0020, 0x000e);
const gdcm::Tag kSeriesNumber(0x0020, 0x0011);
const gdcm::Tag kInstanceNumber(0x0020, 0x0013);
const gdcm::Tag kImagePosition(0x0020, 0x0032);
const gdcm::Tag kImageOrientation(0x0020, 0x0037);
const gdcm::Tag kSamplesPerPixel(0x0028, 0x0002);
const gdcm::Tag kPhotometric(0x0028, 0x0004);
const gdcm::Tag kNumberOfFrames(0x0028, 0x0008);
const gdcm::Tag kRows(0x0028, 0x0010);
const gdcm::Tag kColumns(0x0028, 0x0011);
const gdcm::Tag kPixelSpacing(0x0028, 0x0030);
const gdcm::Tag kRescaleIntercept(0x0028, 0x1052);
const gdcm::Tag kRescaleSlope(0x0028, 0x1053);
// Enhanced multi-frame functional groups.
const gdcm::Tag kSharedGroups(0x5200, 0x9229);
const gdcm::Tag kPerFrameGroups(0x5200, 0x9230);
const gdcm::Tag kPixelMeasures(0x0028, 0x9110);
const gdcm::Tag kPlanePosition(0x0020, 0x9113);
const gdcm::Tag kPlaneOrientation(0x0020, 0x9116);
const gdcm::Tag kPixelValueTransformation(0x0028, 0x9145);

std::string trim(std::string_view s) {
  size_t b = 0, e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\0' || s[b] == '\t' || s[b] == '\r' || s[b] == '\n')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\0' || s[e - 1] == '\t' || s[e - 1] == '\r' || s[e - 1] == '\n')) --e;
  return std::string(s.substr(b, e - b));
}

/// Parses a backslash-separated list of decimal numbers (DS / IS), locale-independently.
std::vector<double> parse_numbers(std::string_view s) {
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

std::optional<double> parse_number(std::string_view s) {
  auto v = parse_numbers(s);
  if (v.size() != 1) return std::nullopt;
  return v[0];
}

std::string fmt(double v, int precision = 3) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(precision) << v;
  return s.str();
}

/// A text value as UTF-8: Latin-1 (ISO_IR 100, the common one) is converted; in other character
/// sets, bytes that do not form valid UTF-8 become '?', so the text is always safe to print or
/// put into JSON.
std::string to_utf8(const std::string& raw, const std::string& charset) {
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
std::string display_name(const std::string& file, const std::string& root) {
  if (root.empty()) return file;
  const fs::path rel = fs::path(file).lexically_relative(fs::path(root));
  if (rel.empty() || rel.native().rfind("..", 0) == 0) return file;
  return rel.string();
}

/// Makes GDCM quiet: we report problems ourselves, as IoError.
void silence_gdcm() {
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

class StructureWalk {
 public:
  explicit StructureWalk(const std::string& file) : f_(file, std::ios::binary) {
    std::error_code ec;
    size_ = fs::file_size(file, ec);
    if (ec) size_ = 0;
  }

  /// Returns the verdict; `problem` says where a truncated or corrupt file goes wrong.
  Structure run(std::string& problem) {
    unsigned char pre[132];
    if (size_ < 132 || !read(pre, 132) || std::memcmp(pre + 128, "DICM", 4) != 0) return bare(problem);
    // File meta information: explicit VR little endian, group 0002.
    std::string ts, sop_class;
    while (true) {
      const uintmax_t pos = tell();
      if (pos == size_) return verdict(problem, Step::kTruncated, "it ends after its file meta information");
      unsigned char h[12];
      if (pos + 8 > size_ || !read(h, 8))
        return verdict(problem, Step::kTruncated, "it ends inside its file meta information");
      const unsigned group = u16(h, false), element = u16(h + 2, false);
      if (group != 0x0002) {
        seek(pos);
        break;
      }
      if (!valid_vr(char(h[4]), char(h[5]))) {
        // An implicit VR meta group (old, non-conformant) is GDCM's to judge; an explicit one that
        // turns bad half-way is corrupt (and would trip an assertion in GDCM).
        if (pos == 132 && element == 0x0000 && u32(h + 4, false) == 4) return Structure::kComplete;
        return verdict(problem, Step::kCorrupt,
                       "invalid value representation in its file meta information (at byte " + std::to_string(pos) + ")");
      }
      uint32_t length = u16(h + 6, false);
      if (long_vr(char(h[4]), char(h[5]))) {
        if (pos + 12 > size_ || !read(h + 8, 4))
          return verdict(problem, Step::kTruncated, "it ends inside its file meta information");
        length = u32(h + 8, false);
      }
      if (length == kUndefined) return Structure::kComplete;
      if (tell() + length > size_) return verdict(problem, Step::kTruncated, "it ends inside its file meta information");
      if ((element == 0x0010 || element == 0x0002) && length < 128) {  // transfer syntax, SOP class
        std::string v(length, '\0');
        if (!read(reinterpret_cast<unsigned char*>(v.data()), length)) return Structure::kComplete;
        (element == 0x0010 ? ts : sop_class) = trim(v);
      } else {
        seek(tell() + length);
      }
    }
    if (sop_class == "1.2.840.10008.1.3.10") return Structure::kDirectory;  // a DICOMDIR: no images
    if (ts == "1.2.840.10008.1.2.1.99") return Structure::kComplete;        // deflated: zlib checks it
    const bool implicit = ts == "1.2.840.10008.1.2";
    const bool big = ts == "1.2.840.10008.1.2.2";
    rle_ = ts == "1.2.840.10008.1.2.5";
    return verdict(problem, dataset(implicit, big, 0, size_, false), problem_);
  }

 private:
  enum class Step { kOk, kTruncated, kCorrupt, kUnknown };
  static constexpr uint32_t kUndefined = 0xffffffffu;

  /// A file with no preamble and "DICM": at most a bare data set (old ACR-NEMA style files, some
  /// writers). GDCM guesses its encoding and, on a truncated one, trips assertions that abort the
  /// process (any cut of pydicom's ExplVR_LitEndNoMeta.dcm does), so such a file reaches GDCM only
  /// when its whole structure walks cleanly here, in the encoding its first element shows.
  Structure bare(std::string& problem) {
    f_.clear();
    seek(0);
    unsigned char h[8];
    if (size_ < 8 || !read(h, 8)) return Structure::kNotDicom;
    const auto first_group = [](unsigned g) { return g == 0x0000 || g == 0x0002 || g == 0x0004 || g == 0x0008; };
    const bool explicit_vr = valid_vr(char(h[4]), char(h[5]));
    bool implicit = false, big = false;
    if (explicit_vr && first_group(u16(h, false))) {
    } else if (explicit_vr && first_group(u16(h, true))) {
      big = true;
    } else if (first_group(u16(h, false))) {
      implicit = true;
    } else {
      return Structure::kNotDicom;  // a README, a thumbnail, ...
    }
    seek(0);
    const Step s = dataset(implicit, big, 0, size_, false);
    if (s == Step::kUnknown) return Structure::kNotDicom;
    return verdict(problem, s, problem_);
  }

  Structure verdict(std::string& problem, Step s, const std::string& why) {
    problem = why;
    switch (s) {
      case Step::kTruncated: return Structure::kTruncated;
      case Step::kCorrupt: return Structure::kCorrupt;
      default: return Structure::kComplete;
    }
  }

  static bool valid_vr(char a, char b) {
    static const char* vrs[] = {"AE", "AS", "AT", "CS", "DA", "DS", "DT", "FD", "FL", "IS", "LO", "LT", "OB", "OD",
                                "OF", "OL", "OV", "OW", "PN", "SH", "SL", "SQ", "SS", "ST", "SV", "TM", "UC", "UI",
                                "UL", "UN", "UR", "US", "UT", "UV"};
    return std::any_of(std::begin(vrs), std::end(vrs), [&](const char* v) { return v[0] == a && v[1] == b; });
  }
  static bool long_vr(char a, char b) {
    static const char* vrs[] = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ", "SV", "UC", "UN", "UR", "UT", "UV"};
    return std::any_of(std::begin(vrs), std::end(vrs), [&](const char* v) { return v[0] == a && v[1] == b; });
  }

  bool read(unsigned char* dst, size_t n) {
    f_.read(reinterpret_cast<char*>(dst), std::streamsize(n));
    return size_t(f_.gcount()) == n;
  }
  uintmax_t tell() { return uintmax_t(f_.tellg()); }
  void seek(uintmax_t pos) { f_.seekg(std::streamoff(pos)); }
  static uint16_t u16(const unsigned char* p, bool big) {
    return big ? uint16_t(p[0] << 8 | p[1]) : uint16_t(p[1] << 8 | p[0]);
  }
  static uint32_t u32(const unsigned char* p, bool big) {
    return big ? uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | p[3]
               : uint32_t(p[3]) << 24 | uint32_t(p[2]) << 16 | uint32_t(p[1]) << 8 | p[0];
  }
  static std::string tag_text(unsigned group, unsigned element) {
    std::ostringstream s;
    s << "(" << std::hex << std::setfill('0') << std::setw(4) << group << "," << std::setw(4) << element << ")";
    return s.str();
  }
  /// An element at `at` needing `needed` bytes overruns `limit`: the end of the file (truncated)
  /// or the end of the sequence item holding it (corrupt).
  Step overrun(unsigned group, unsigned element, uintmax_t at, uintmax_t needed, uintmax_t limit) {
    if (limit >= size_) {
      problem_ = "element " + tag_text(group, element) + " at byte " + std::to_string(at) + " needs " +
                 std::to_string(needed) + " bytes, the file ends at " + std::to_string(size_);
      return Step::kTruncated;
    }
    problem_ = "element " + tag_text(group, element) + " at byte " + std::to_string(at) +
               " runs past the end of its sequence item (byte " + std::to_string(limit) + ")";
    return Step::kCorrupt;
  }

  /// Elements up to `limit` (a defined length) or an item delimiter (`in_item` of undefined length).
  Step dataset(bool implicit, bool big, int depth, uintmax_t limit, bool in_item) {
    if (depth > 64) return Step::kUnknown;
    while (true) {
      const uintmax_t pos = tell();
      if (pos >= limit) {
        if (!in_item || limit < size_) return Step::kOk;
        problem_ = "it ends inside a sequence item (at byte " + std::to_string(size_) + ")";
        return Step::kTruncated;
      }
      unsigned char h[12];
      if (pos + 8 > limit || !read(h, 8)) return overrun(0, 0, pos, 8, limit);
      const unsigned group = u16(h, big), element = u16(h + 2, big);
      if (group == 0xfffe) {  // item delimiter: tag + 4-byte length, no VR
        if (element == 0xe00d && in_item) return Step::kOk;
        // An item or delimiter tag where a data element must be is invalid DICOM, and GDCM asserts
        // on it (`TagField != Tag(0xfffe,0xe0dd)`, gdcmVR16ExplicitDataElement.txx), aborting.
        problem_ = "item tag " + tag_text(group, element) + " where a data element must be (at byte " + std::to_string(pos) + ")";
        return Step::kCorrupt;
      }
      uint32_t length = 0;
      bool nested_implicit = implicit, nested_big = big, sequence = false, may_nest = true;
      if (implicit) {
        length = u32(h + 4, big);
      } else {
        const char a = char(h[4]), b = char(h[5]);
        if (!valid_vr(a, b)) {
          // GDCM reads an element without a valid VR as implicit VR (a 4-byte length) and goes on
          // (its ExplicitImplicitDataElement); walk it the same way, so that a length it would
          // allocate before finding the file too short (up to 4 GiB) is caught here first.
          length = u32(h + 4, big);
          if (length == kUndefined) {  // GDCM reads on past it and may then allocate anything
            problem_ = "element " + tag_text(group, element) + " at byte " + std::to_string(pos) +
                       " has no valid value representation and an undefined length";
            return Step::kCorrupt;
          }
          const uintmax_t value = tell();
          if (value + length > limit) return overrun(group, element, pos, value - pos + length, limit);
          seek(value + length);
          continue;
        }
        length = u16(h + 6, big);
        if (long_vr(a, b)) {
          if (pos + 12 > limit || !read(h + 8, 4)) return overrun(group, element, pos, 12, limit);
          length = u32(h + 8, big);
        }
        sequence = a == 'S' && b == 'Q';
        may_nest = sequence || (a == 'U' && b == 'N') || (a == 'O' && (b == 'B' || b == 'W'));
        if (a == 'U' && b == 'N') {  // UN of undefined length holds implicit VR little endian
          nested_implicit = true;
          nested_big = false;
        }
      }
      if (length == kUndefined) {
        if (!may_nest) return Step::kUnknown;
        const Step r = items(nested_implicit, nested_big, depth + 1, group, element, limit, true);
        if (r != Step::kOk) return r;
        continue;
      }
      const uintmax_t value = tell();
      if (value + length > limit) return overrun(group, element, pos, value - pos + length, limit);
      if (sequence && length > 0) {  // explicit SQ of defined length: check its items too
        const Step r = items(implicit, big, depth + 1, group, element, value + length, false);
        if (r != Step::kOk) return r;
      }
      seek(value + length);
    }
  }

  /// An RLE frame's 64-byte header (PS3.5 G.5: the segment count, 1..15, and offsets that start
  /// at 64, increase and stay inside the fragment). GDCM's RLE decoder trusts it: a bad count
  /// (0x00100002 in fuzz_dicom crash-59a178d0) made it read far outside its buffer (SIGSEGV).
  Step rle_header(uintmax_t at, uint32_t length) {
    unsigned char h[64];
    const auto bad = [&](const std::string& why) {
      problem_ = "RLE frame at byte " + std::to_string(at) + ": " + why;
      return Step::kCorrupt;
    };
    if (length < 64 || !read(h, 64)) return bad("shorter than its 64-byte header");
    const uint32_t segments = u32(h, false);
    if (segments < 1 || segments > 15) return bad("header says " + std::to_string(segments) + " segments (1 to 15 allowed)");
    uint32_t previous = 0;
    for (uint32_t k = 0; k < segments; ++k) {
      const uint32_t offset = u32(h + 4 + 4 * k, false);
      if ((k == 0 && offset != 64) || (k > 0 && offset <= previous) || offset >= length)
        return bad("segment " + std::to_string(k + 1) + " starts at offset " + std::to_string(offset) +
                   " (the first must start at 64, each after the one before, inside the " + std::to_string(length) + "-byte frame)");
      previous = offset;
    }
    return Step::kOk;
  }

  /// Items of a sequence (or encapsulated pixel data) up to its delimiter (`undefined`) or `limit`.
  Step items(bool implicit, bool big, int depth, unsigned group, unsigned element, uintmax_t limit, bool undefined) {
    int fragment = 0;
    while (true) {
      const uintmax_t pos = tell();
      if (!undefined && pos >= limit) return Step::kOk;
      if (pos + 8 > limit) {
        if (limit >= size_) {
          problem_ = "it ends inside the sequence " + tag_text(group, element) + " (at byte " + std::to_string(size_) + ")";
          return Step::kTruncated;
        }
        problem_ = "sequence " + tag_text(group, element) + " runs past the end of its parent (byte " +
                   std::to_string(limit) + ")";
        return Step::kCorrupt;
      }
      unsigned char h[8];
      if (!read(h, 8)) return Step::kUnknown;
      const unsigned g = u16(h, big), e = u16(h + 2, big);
      const uint32_t length = u32(h + 4, big);
      if (g != 0xfffe && group == 0x7fe0 && undefined) {
        // Fragments that stop without their delimiter: GDCM ends the pixel data there and reads on
        // from this tag as the next element; so do we.
        seek(pos);
        return Step::kOk;
      }
      if (g != 0xfffe) return Step::kUnknown;
      if (e == 0xe0dd && undefined) return Step::kOk;
      if (e != 0xe000) return Step::kUnknown;
      if (length == kUndefined) {
        const Step r = dataset(implicit, big, depth + 1, limit, true);
        if (r != Step::kOk) return r;
      } else {
        const uintmax_t value = tell();
        if (value + length > limit) return overrun(group, element, pos, 8 + uintmax_t(length), limit);
        // Pixel data fragments hold no elements; sequence items hold a data set.
        const bool fragments = group == 0x7fe0;
        if (!fragments) {
          const Step r = dataset(implicit, big, depth + 1, value + length, false);
          if (r != Step::kOk) return r;
        } else if (rle_ && fragment++ > 0) {  // the first item is the basic offset table
          const Step r = rle_header(value, length);
          if (r != Step::kOk) return r;
        }
        seek(value + length);
      }
    }
  }

  std::ifstream f_;
  uintmax_t size_ = 0;
  std::string problem_;
  bool rle_ = false;  // the data set is RLE Lossless (1.2.840.10008.1.2.5)
};

Structure check_structure(const std::string& file, std::string& problem) {
  StructureWalk w(file);
  return w.run(problem);
}

/// The files below `path` (recursively), or `path` itself when it is a file, sorted.
std::vector<std::string> collect_files(const std::string& path, bool& is_folder) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw IoError(path, "no such file or folder");
  is_folder = fs::is_directory(path, ec);
  std::vector<std::string> files;
  if (is_folder) {
    gdcm::Directory dir;
    dir.Load(path, true);
    files = dir.GetFilenames();
  } else {
    files.push_back(path);
  }
  std::sort(files.begin(), files.end());
  return files;
}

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

/// Scans `files`; a file that looks like DICOM (has the "DICM" magic, or starts like a bare data
/// set) but does not parse is an error naming it (rather than a silently missing slice).
std::unique_ptr<Scan> scan_files(const std::string& path, const std::vector<std::string>& files, bool is_folder) {
  silence_gdcm();
  auto scan = std::make_unique<Scan>();
  for (const gdcm::Tag& t :
       {kCharacterSet, kSopClass, kModality, kSeriesDescription, kPatientName, kPatientId, kSliceThickness, kSpacingBetweenSlices,
        kSeriesUid, kSeriesNumber, kInstanceNumber, kImagePosition, kImageOrientation, kSamplesPerPixel, kPhotometric,
        kNumberOfFrames, kRows, kColumns, kPixelSpacing, kRescaleIntercept, kRescaleSlope})
    scan->scanner.AddTag(t);
  std::vector<std::string> candidates;
  std::vector<bool> part10;
  for (const std::string& f : files) {
    std::string problem;
    const Structure st = check_structure(f, problem);
    if (st == Structure::kTruncated) throw IoError(f, "truncated DICOM file: " + problem);
    if (st == Structure::kCorrupt) throw IoError(f, "corrupt DICOM file: " + problem);
    if (st == Structure::kDirectory) continue;  // DICOMDIR: an index, no images
    if (st == Structure::kNotDicom) {           // not given to GDCM at all
      if (!is_folder) throw IoError(path, "cannot be parsed as DICOM (not a DICOM file, or a truncated or corrupt one)");
      continue;
    }
    candidates.push_back(f);
    part10.push_back(st == Structure::kComplete);
  }
  scan->scanner.Scan(candidates);
  for (size_t n = 0; n < candidates.size(); ++n) {
    const std::string& f = candidates[n];
    if (!scan->scanner.IsKey(f.c_str())) {
      if (!is_folder)
        throw IoError(path, "cannot be parsed as DICOM (not a DICOM file, or a truncated or corrupt one)");
      if (part10[n]) throw IoError(f, "truncated or corrupt DICOM file (GDCM cannot parse it)");
      continue;  // not DICOM: a README, a thumbnail...
    }
    const std::string rows = scan->value(f, kRows), cols = scan->value(f, kColumns);
    if (rows.empty() || cols.empty() || rows == "0" || cols == "0") continue;  // DICOMDIR, reports, ...
    scan->images.push_back(f);
  }
  return scan;
}

std::vector<DicomSeriesInfo> group_series(const Scan& scan, std::map<std::string, std::vector<std::string>>& files_of) {
  std::map<std::string, DicomSeriesInfo> by_uid;
  std::map<std::string, double> number_of;
  for (const std::string& f : scan.images) {
    const std::string uid = scan.value(f, kSeriesUid);
    auto [it, inserted] = by_uid.try_emplace(uid);
    if (inserted) {
      it->second.series_uid = uid;
      it->second.description = scan.text(f, kSeriesDescription);
      it->second.modality = scan.value(f, kModality);
      number_of[uid] = parse_number(scan.value(f, kSeriesNumber)).value_or(std::numeric_limits<double>::max());
    }
    it->second.image_count++;
    files_of[uid].push_back(f);
  }
  std::vector<DicomSeriesInfo> out;
  for (auto& [uid, info] : by_uid) out.push_back(info);
  std::stable_sort(out.begin(), out.end(), [&](const DicomSeriesInfo& a, const DicomSeriesInfo& b) {
    return number_of[a.series_uid] < number_of[b.series_uid];
  });
  return out;
}

std::string describe_series(const std::vector<DicomSeriesInfo>& series) {
  std::string s;
  for (size_t n = 0; n < series.size(); ++n) {
    const DicomSeriesInfo& i = series[n];
    if (n) s += "; ";
    s += (i.series_uid.empty() ? std::string("(no series UID)") : i.series_uid) + " (" +
         std::to_string(i.image_count) + (i.image_count == 1 ? " image" : " images");
    if (!i.modality.empty()) s += ", " + i.modality;
    if (!i.description.empty()) s += ", \"" + i.description + "\"";
    s += ")";
  }
  return s;
}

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

Pixels load_pixels(const std::string& file, bool keep_dataset) {
  gdcm::ImageReader reader;
  reader.SetFileName(file.c_str());
  if (!reader.Read()) throw IoError(file, "GDCM cannot read this DICOM image (truncated or corrupt file?)");
  const gdcm::Image& image = reader.GetImage();
  Pixels p;
  p.format = image.GetPixelFormat();
  p.photometric = trim(image.GetPhotometricInterpretation().GetString() ? image.GetPhotometricInterpretation().GetString() : "");
  const unsigned* d = image.GetDimensions();
  p.dims[0] = d[0];
  p.dims[1] = d[1];
  p.dims[2] = image.GetNumberOfDimensions() >= 3 ? d[2] : 1;
  if (p.format.GetSamplesPerPixel() != 1)
    throw IoError(file, "colour (RGB) image with " + std::to_string(p.format.GetSamplesPerPixel()) +
                            " samples per pixel; only grey-scale (scalar) images can be read");
  if (p.photometric.rfind("MONOCHROME", 0) != 0)
    throw IoError(file, "photometric interpretation " + (p.photometric.empty() ? std::string("unknown") : p.photometric) +
                            " is not grey-scale (only MONOCHROME1/2 scalar images can be read, not RGB or palette)");
  const unsigned bits_allocated = p.format.GetBitsAllocated();
  if (bits_allocated != 8 && bits_allocated != 16 && bits_allocated != 32 && bits_allocated != 64)
    throw IoError(file, "unsupported pixel format: " + std::to_string(bits_allocated) +
                            " bits allocated per pixel (a binary segmentation or packed image?); only 8, 16, 32 "
                            "or 64-bit grey-scale pixels can be read");
  const unsigned long length = image.GetBufferLength();
  const size_t bytes_per_sample = (p.format.GetBitsAllocated() + 7u) / 8u;
  const size_t expected = size_t(p.dims[0]) * p.dims[1] * p.dims[2] * bytes_per_sample;
  const std::string ts = reader.GetFile().GetHeader().GetDataSetTransferSyntax().GetString()
                             ? reader.GetFile().GetHeader().GetDataSetTransferSyntax().GetString()
                             : "?";
  if (length < expected)
    throw IoError(file, "pixel data is truncated or has the wrong size (" + std::to_string(length) + " bytes, " +
                            std::to_string(expected) + " needed)");
  p.buffer.resize(length);
  if (!image.GetBuffer(p.buffer.data()))
    throw IoError(file, "cannot decode the pixel data (transfer syntax " + ts +
                            "): truncated, corrupt, or a compression GDCM does not support");
  for (int a = 0; a < 3; ++a) {
    p.origin[a] = image.GetOrigin(unsigned(a));
    p.spacing[a] = image.GetSpacing(unsigned(a));
  }
  for (int a = 0; a < 6; ++a) p.cosines[a] = image.GetDirectionCosines(unsigned(a));
  p.slope = image.GetSlope();
  p.intercept = image.GetIntercept();
  if (keep_dataset) p.dataset = reader.GetFile().GetDataSet();
  return p;
}

template <class T>
T load_as(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

/// Converts one frame of `px` into `out` (n values) as round(stored * slope + intercept).
void convert_frame(const Pixels& px, size_t frame, double slope, double intercept, int16_t* out,
                   const std::string& file) {
  const size_t n = size_t(px.dims[0]) * px.dims[1];
  const gdcm::PixelFormat::ScalarType st = px.format.GetScalarType();
  const unsigned bits_stored = px.format.GetBitsStored();
  const bool is_signed = px.format.GetPixelRepresentation() == 1;

  auto out_of_range = [&](double hu, double stored) {
    std::ostringstream s;
    s.precision(10);
    s << "voxel value " << hu << " (stored " << stored << " x rescale slope " << slope << " + intercept " << intercept
      << ") is out of the int16 range og volumes hold";
    throw IoError(file, s.str());
  };

  auto run = [&](auto tag) {
    using T = decltype(tag);
    const size_t bytes = sizeof(T);
    const char* src = px.buffer.data() + frame * n * bytes;
    // Integer samples with fewer stored than allocated bits: mask the unused bits (overlays) and
    // sign-extend signed values.
    int64_t mask = -1;
    bool extend = false;
    if constexpr (std::is_integral_v<T>) {
      if (bits_stored > 0 && bits_stored < 8 * sizeof(T)) {
        mask = (int64_t(1) << bits_stored) - 1;
        extend = is_signed;
      }
    }
    auto stored_value = [&](size_t idx) -> double {
      const T raw = load_as<T>(src + idx * bytes);
      if constexpr (std::is_integral_v<T>) {
        int64_t v = int64_t(raw);
        if (mask != -1) {
          v &= mask;
          if (extend && (v >> (bits_stored - 1)) & 1) v -= int64_t(1) << bits_stored;
        }
        return double(v);
      } else {
        return double(raw);
      }
    };
    const bool integral_shift = std::is_integral_v<T> && slope == 1.0 && intercept == std::floor(intercept) &&
                                std::abs(intercept) < 1e9;
    if (integral_shift) {
      const int64_t shift = int64_t(intercept);
      for (size_t idx = 0; idx < n; ++idx) {
        const int64_t v = int64_t(stored_value(idx)) + shift;
        if (v < INT16_MIN || v > INT16_MAX) out_of_range(double(v), double(v - shift));
        out[idx] = int16_t(v);
      }
    } else {
      for (size_t idx = 0; idx < n; ++idx) {
        const double s = stored_value(idx);
        const double v = std::nearbyint(s * slope + intercept);
        if (!(v >= INT16_MIN && v <= INT16_MAX)) out_of_range(s * slope + intercept, s);
        out[idx] = int16_t(v);
      }
    }
  };

  switch (st) {
    case gdcm::PixelFormat::UINT8: run(uint8_t{}); break;
    case gdcm::PixelFormat::INT8: run(int8_t{}); break;
    case gdcm::PixelFormat::UINT16: run(uint16_t{}); break;
    case gdcm::PixelFormat::INT16: run(int16_t{}); break;
    case gdcm::PixelFormat::UINT32: run(uint32_t{}); break;
    case gdcm::PixelFormat::INT32: run(int32_t{}); break;
    case gdcm::PixelFormat::FLOAT32: run(float{}); break;
    case gdcm::PixelFormat::FLOAT64: run(double{}); break;
    default:
      throw IoError(file, std::string("unsupported pixel format ") + px.format.GetScalarTypeAsString() + " (" +
                              std::to_string(px.format.GetBitsAllocated()) + " bits allocated)");
  }
}

// --------------------------------------------------------------------------------------------
// Geometry

/// One 2-D image of the series: a single-frame file, or one frame of a multi-frame file.
struct Frame {
  std::string file;
  size_t frame = 0;  // index within the file's pixels
  int rows = 0, cols = 0;
  bool has_position = false, has_orientation = false, has_spacing = false;
  Eigen::Vector3d position{0, 0, 0};
  std::array<double, 6> orientation{1, 0, 0, 0, 1, 0};
  double row_spacing = 1.0, col_spacing = 1.0;  // PixelSpacing: between rows \ between columns
  double slope = 1.0, intercept = 0.0;
  double distance = 0.0;  // along the normal
  bool multi = false;
  std::string name;  // the file as messages name it (relative to the folder read)
  std::string label() const { return multi ? name + " frame " + std::to_string(frame + 1) : name; }
};

void set_position(Frame& f, const std::string& s) {
  auto v = parse_numbers(s);
  if (v.size() == 3) {
    f.position = Eigen::Vector3d(v[0], v[1], v[2]);
    f.has_position = true;
  }
}
void set_orientation(Frame& f, const std::string& s) {
  auto v = parse_numbers(s);
  if (v.size() == 6) {
    std::copy(v.begin(), v.end(), f.orientation.begin());
    f.has_orientation = true;
  }
}
void set_spacing(Frame& f, const std::string& s) {
  auto v = parse_numbers(s);
  if (v.size() == 2 && v[0] > 0 && v[1] > 0) {
    f.row_spacing = v[0];
    f.col_spacing = v[1];
    f.has_spacing = true;
  }
}
void set_rescale(Frame& f, const std::string& slope, const std::string& intercept) {
  if (auto s = parse_number(slope); s && *s != 0.0) f.slope = *s;
  if (auto i = parse_number(intercept)) f.intercept = *i;
}

/// The string value of a data element of `ds` ("" when absent or not a byte value).
std::string element_string(const gdcm::DataSet& ds, const gdcm::Tag& t) {
  if (!ds.FindDataElement(t)) return {};
  const gdcm::ByteValue* bv = ds.GetDataElement(t).GetByteValue();
  if (!bv || !bv->GetPointer()) return {};
  return trim(std::string_view(bv->GetPointer(), bv->GetLength()));
}

/// The items of sequence `t` of `ds`, as copies (empty when absent).
std::vector<gdcm::DataSet> sequence_items(const gdcm::DataSet& ds, const gdcm::Tag& t) {
  std::vector<gdcm::DataSet> out;
  if (!ds.FindDataElement(t)) return out;
  gdcm::SmartPointer<gdcm::SequenceOfItems> sq = ds.GetDataElement(t).GetValueAsSQ();
  if (!sq) return out;
  for (gdcm::SequenceOfItems::SizeType n = 1; n <= sq->GetNumberOfItems(); ++n)
    out.push_back(sq->GetItem(n).GetNestedDataSet());
  return out;
}

/// A value from a functional group macro: the per-frame group first, then the shared one.
std::string group_value(const gdcm::DataSet* per_frame, const gdcm::DataSet* shared, const gdcm::Tag& macro,
                        const gdcm::Tag& t) {
  for (const gdcm::DataSet* g : {per_frame, shared}) {
    if (!g) continue;
    auto items = sequence_items(*g, macro);
    if (!items.empty()) {
      std::string v = element_string(items[0], t);
      if (!v.empty()) return v;
    }
  }
  return {};
}

/// The frames of a multi-frame file, from its functional groups (enhanced IODs) or, failing that,
/// from GDCM's geometry (frames stacked along the normal at GDCM's slice spacing).
std::vector<Frame> multi_frames(const std::string& file, const std::string& name, const Pixels& px,
                                const Scan& scan) {
  const auto shared_items = sequence_items(px.dataset, kSharedGroups);
  const auto per_frame_items = sequence_items(px.dataset, kPerFrameGroups);
  const gdcm::DataSet* shared = shared_items.empty() ? nullptr : &shared_items[0];
  std::vector<Frame> frames(px.dims[2]);
  const bool enhanced = per_frame_items.size() == px.dims[2];
  for (size_t n = 0; n < frames.size(); ++n) {
    Frame& f = frames[n];
    f.file = file;
    f.name = name;
    f.frame = n;
    f.multi = true;
    f.cols = int(px.dims[0]);
    f.rows = int(px.dims[1]);
    const gdcm::DataSet* per = enhanced ? &per_frame_items[n] : nullptr;
    set_position(f, group_value(per, shared, kPlanePosition, kImagePosition));
    set_orientation(f, group_value(per, shared, kPlaneOrientation, kImageOrientation));
    set_spacing(f, group_value(per, shared, kPixelMeasures, kPixelSpacing));
    const std::string slope = group_value(per, shared, kPixelValueTransformation, kRescaleSlope);
    const std::string intercept = group_value(per, shared, kPixelValueTransformation, kRescaleIntercept);
    if (!slope.empty() || !intercept.empty()) {
      set_rescale(f, slope, intercept);
    } else if (scan.has(file, kRescaleSlope) || scan.has(file, kRescaleIntercept)) {
      set_rescale(f, scan.value(file, kRescaleSlope), scan.value(file, kRescaleIntercept));
    } else {
      f.slope = px.slope != 0.0 ? px.slope : 1.0;
      f.intercept = px.intercept;
    }
    if (!f.has_orientation) set_orientation(f, scan.value(file, kImageOrientation));
    if (!f.has_spacing) set_spacing(f, scan.value(file, kPixelSpacing));
    if (!f.has_orientation) {
      std::copy(px.cosines, px.cosines + 6, f.orientation.begin());
      f.has_orientation = true;
    }
    if (!f.has_spacing) {
      f.col_spacing = px.spacing[0] > 0 ? px.spacing[0] : 1.0;
      f.row_spacing = px.spacing[1] > 0 ? px.spacing[1] : 1.0;
    }
  }
  const bool all_positions = std::all_of(frames.begin(), frames.end(), [](const Frame& f) { return f.has_position; });
  if (!all_positions) {  // no per-frame positions: GDCM's origin and slice spacing
    const Eigen::Vector3d r(frames[0].orientation[0], frames[0].orientation[1], frames[0].orientation[2]);
    const Eigen::Vector3d c(frames[0].orientation[3], frames[0].orientation[4], frames[0].orientation[5]);
    const Eigen::Vector3d normal = r.cross(c).normalized();
    const double dz = px.spacing[2] != 0.0 ? px.spacing[2] : 1.0;
    for (size_t n = 0; n < frames.size(); ++n) {
      frames[n].position = Eigen::Vector3d(px.origin[0], px.origin[1], px.origin[2]) + double(n) * dz * normal;
      frames[n].has_position = true;
    }
  }
  return frames;
}

struct Grid {
  Eigen::Matrix3d direction = Eigen::Matrix3d::Identity();
  Eigen::Vector3d origin{0, 0, 0};
  Eigen::Vector3d spacing{1, 1, 1};
};

/// Checks the frames form a regular grid and sorts them along the normal.
Grid order_frames(const std::string& path, std::vector<Frame>& frames, double single_slice_spacing) {
  const Frame& f0 = frames.front();
  for (const Frame& f : frames) {
    if (f.rows != f0.rows || f.cols != f0.cols)
      throw IoError(path, "mixed image size in the series: " + f0.label() + " is " + std::to_string(f0.cols) + "x" +
                              std::to_string(f0.rows) + ", " + f.label() + " is " + std::to_string(f.cols) + "x" +
                              std::to_string(f.rows) + " (columns x rows)");
    if (frames.size() > 1 && (!f.has_position || !f.has_orientation))
      throw IoError(f.file, std::string("image has no ") +
                                (f.has_position ? "Image Orientation (Patient)" : "Image Position (Patient)") +
                                "; the slices of the series cannot be ordered");
    for (int a = 0; a < 6; ++a)
      if (std::abs(f.orientation[size_t(a)] - f0.orientation[size_t(a)]) > 1e-4)
        throw IoError(path, "mixed orientation in the series: " + f.label() +
                                " has a different Image Orientation (Patient) than " + f0.label());
    if (std::abs(f.row_spacing - f0.row_spacing) > 1e-4 * f0.row_spacing ||
        std::abs(f.col_spacing - f0.col_spacing) > 1e-4 * f0.col_spacing)
      throw IoError(path, "mixed pixel spacing in the series: " + f.label() + " differs from " + f0.label());
  }

  Eigen::Vector3d r(f0.orientation[0], f0.orientation[1], f0.orientation[2]);
  Eigen::Vector3d c(f0.orientation[3], f0.orientation[4], f0.orientation[5]);
  if (!(r.norm() > 0.5 && c.norm() > 0.5) || std::abs(r.normalized().dot(c.normalized())) > 1e-3)
    throw IoError(f0.file, "Image Orientation (Patient) is not two perpendicular unit vectors");
  r.normalize();
  c = (c - c.dot(r) * r).normalized();
  const Eigen::Vector3d normal = r.cross(c);

  for (Frame& f : frames) f.distance = f.position.dot(normal);
  std::stable_sort(frames.begin(), frames.end(), [](const Frame& a, const Frame& b) { return a.distance < b.distance; });

  Grid g;
  g.direction.col(0) = r;
  g.direction.col(1) = c;
  g.direction.col(2) = normal;
  g.origin = frames.front().position;
  g.spacing = Eigen::Vector3d(f0.col_spacing, f0.row_spacing, single_slice_spacing);
  if (frames.size() == 1) return g;

  // Duplicate positions.
  for (size_t k = 1; k < frames.size(); ++k)
    if (frames[k].distance - frames[k - 1].distance < 1e-3)
      throw IoError(path, "duplicate slice position: " + frames[k - 1].label() + " and " + frames[k].label() +
                              " are both at " + fmt(frames[k].distance) +
                              " mm along the slice normal (several acquisitions or echoes in one series?)");
  // Gantry tilt: the slices must be stacked along their normal.
  double worst_angle = 0.0;
  size_t worst = 0;
  for (size_t k = 1; k < frames.size(); ++k) {
    const Eigen::Vector3d off = frames[k].position - frames[0].position;
    const double along = off.dot(normal);
    const double sideways = (off - along * normal).norm();
    const double angle = rad_to_deg(std::atan2(sideways, std::abs(along)));
    if (sideways > 0.02 && angle > 0.1 && angle > worst_angle) {
      worst_angle = angle;
      worst = k;
    }
  }
  if (worst)
    throw IoError(path, "gantry tilt of " + fmt(worst_angle, 2) +
                            " degrees: the slice positions are not stacked along the slice normal (" +
                            frames[worst].label() + " is off by " +
                            fmt(((frames[worst].position - frames[0].position) -
                                 (frames[worst].position - frames[0].position).dot(normal) * normal)
                                    .norm()) +
                            " mm sideways); tilted series are not supported, resample it first");
  // Regular spacing.
  std::vector<double> gaps;
  for (size_t k = 1; k < frames.size(); ++k) gaps.push_back(frames[k].distance - frames[k - 1].distance);
  std::vector<double> sorted_gaps = gaps;
  std::nth_element(sorted_gaps.begin(), sorted_gaps.begin() + long(sorted_gaps.size() / 2), sorted_gaps.end());
  const double nominal = sorted_gaps[sorted_gaps.size() / 2];
  const double tolerance = std::max(0.01, 0.01 * nominal);
  for (size_t k = 0; k < gaps.size(); ++k)
    if (std::abs(gaps[k] - nominal) > tolerance)
      throw IoError(path, "inconsistent slice spacing: the gap between " + frames[k].label() + " and " +
                              frames[k + 1].label() + " (slices " + std::to_string(k + 1) + " and " +
                              std::to_string(k + 2) + " of " + std::to_string(frames.size()) + ") is " +
                              fmt(gaps[k]) + " mm, the others " + fmt(nominal) + " mm" +
                              (gaps[k] > nominal * 1.5 ? " (a missing slice?)" : ""));
  g.spacing.z() = (frames.back().distance - frames.front().distance) / double(frames.size() - 1);
  return g;
}

}  // namespace

std::vector<DicomSeriesInfo> list_dicom_series_in_process(const std::string& folder) {
  bool is_folder = false;
  const auto files = collect_files(folder, is_folder);
  const auto scan = scan_files(folder, files, is_folder);
  std::map<std::string, std::vector<std::string>> files_of;
  return group_series(*scan, files_of);
}

Volume read_dicom_in_process(const std::string& path, const std::string& series_uid) {
  bool is_folder = false;
  const auto files = collect_files(path, is_folder);
  const auto scan = scan_files(path, files, is_folder);
  if (scan->images.empty())
    throw IoError(path, is_folder ? "no DICOM images found (" + std::to_string(files.size()) +
                                      (files.size() == 1 ? " file" : " files") + " looked at)"
                                  : "DICOM file holds no image");
  std::map<std::string, std::vector<std::string>> files_of;
  const auto series = group_series(*scan, files_of);

  std::string uid = series_uid;
  if (uid.empty()) {
    if (series.size() > 1)
      throw IoError(path, "holds " + std::to_string(series.size()) +
                              " image series; choose one with --series UID: " + describe_series(series));
    uid = series[0].series_uid;
  } else if (!files_of.count(uid)) {
    throw IoError(path, "no series with UID " + uid + " here; the image series found: " + describe_series(series));
  }
  const std::vector<std::string>& series_files = files_of[uid];

  // Early, cheap checks from the scanned header values.
  for (const std::string& f : series_files) {
    const auto samples = parse_number(scan->value(f, kSamplesPerPixel));
    if (samples && *samples != 1.0)
      throw IoError(f, "colour (RGB) image with " + fmt(*samples, 0) +
                           " samples per pixel; only grey-scale (scalar) images can be read");
    // A dose grid is not an image in HU (and GDCM 3.0 aborts on one without Number of Frames).
    if (scan->value(f, kSopClass) == "1.2.840.10008.5.1.4.1.1.481.2")
      throw IoError(f, "is an RT Dose grid, not an image series; only image series (CT, MR, ...) can be read");
    const std::string pi = scan->value(f, kPhotometric);
    if (!pi.empty() && pi.rfind("MONOCHROME", 0) != 0)
      throw IoError(f, "photometric interpretation " + pi +
                           " is not grey-scale (only MONOCHROME1/2 scalar images can be read, not RGB or palette)");
  }

  // Messages name files relative to the folder read (or the file's own folder).
  const std::string root = is_folder ? path : fs::path(path).parent_path().string();

  // Frames: one per single-frame file (from the scan), all frames of multi-frame files (read now).
  std::map<std::string, std::shared_ptr<const Pixels>> loaded;
  std::vector<Frame> frames;
  for (const std::string& f : series_files) {
    // Multi-frame files, and enhanced single-frame ones (their position is in functional groups),
    // are read now; classic single-frame files come from the scan.
    const double n_frames = parse_number(scan->value(f, kNumberOfFrames)).value_or(1.0);
    if (n_frames > 1.0 || (scan->has(f, kNumberOfFrames) && !scan->has(f, kImagePosition))) {
      auto px = std::make_shared<Pixels>(load_pixels(f, true));
      auto mf = multi_frames(f, display_name(f, root), *px, *scan);
      frames.insert(frames.end(), mf.begin(), mf.end());
      px->dataset.Clear();
      loaded[f] = px;
      continue;
    }
    Frame fr;
    fr.file = f;
    fr.name = display_name(f, root);
    fr.rows = int(parse_number(scan->value(f, kRows)).value_or(0));
    fr.cols = int(parse_number(scan->value(f, kColumns)).value_or(0));
    set_position(fr, scan->value(f, kImagePosition));
    set_orientation(fr, scan->value(f, kImageOrientation));
    set_spacing(fr, scan->value(f, kPixelSpacing));
    set_rescale(fr, scan->value(f, kRescaleSlope), scan->value(f, kRescaleIntercept));
    frames.push_back(fr);
  }

  const std::string& first = series_files.front();
  double single_spacing = 1.0;
  if (auto s = parse_number(scan->value(first, kSpacingBetweenSlices)); s && *s > 0) {
    single_spacing = *s;
  } else if (auto t = parse_number(scan->value(first, kSliceThickness)); t && *t > 0) {
    single_spacing = *t;
  }
  const Grid grid = order_frames(is_folder ? path : first, frames, single_spacing);

  Volume v;
  v.dims = {frames[0].cols, frames[0].rows, int(frames.size())};
  v.spacing_mm = grid.spacing;
  v.origin_mm = grid.origin;
  v.direction = grid.direction;
  v.modality = scan->value(first, kModality);
  v.series_description = scan->text(first, kSeriesDescription);
  v.series_uid = uid;
  v.source_format = "dicom";
  v.patient_name = scan->text(first, kPatientName);
  v.patient_id = scan->text(first, kPatientId);
  v.voxels.resize(v.voxel_count());

  const size_t slice_size = size_t(v.dims[0]) * size_t(v.dims[1]);
  // Slices are decoded in parallel; each failure is kept so that the one reported is the first
  // slice's, whatever the timing.
  std::vector<std::exception_ptr> failures(frames.size());
  parallel_for(long(frames.size()), 1, 0, [&](long b, long e) {
    for (long k = b; k < e; ++k) {
      const Frame& f = frames[size_t(k)];
      try {
        std::shared_ptr<const Pixels> px;
        auto it = loaded.find(f.file);  // read-only here: multi-frame files were loaded above
        if (it != loaded.end()) {
          px = it->second;
        } else {
          px = std::make_shared<Pixels>(load_pixels(f.file, false));
        }
        if (int(px->dims[0]) != f.cols || int(px->dims[1]) != f.rows)
          throw IoError(f.file, "pixel data is " + std::to_string(px->dims[0]) + "x" + std::to_string(px->dims[1]) +
                                    ", the header says " + std::to_string(f.cols) + "x" + std::to_string(f.rows));
        if (f.frame >= px->dims[2]) throw IoError(f.file, "frame " + std::to_string(f.frame + 1) + " is missing");
        convert_frame(*px, f.frame, f.slope, f.intercept, v.voxels.data() + size_t(k) * slice_size, f.file);
      } catch (...) {
        failures[size_t(k)] = std::current_exception();
      }
    }
  });
  for (const std::exception_ptr& failure : failures)
    if (failure) std::rethrow_exception(failure);
  return v;
}

// --------------------------------------------------------------------------------------------
// Isolation: GDCM runs in a child process (engine/isolated.h), its result comes back as bytes.

namespace {

IsolationLimits dicom_limits() {
  IsolationLimits limits;
  limits.memory_bytes = default_isolation_memory_bytes();
  limits.crash_message = "the DICOM decoder (GDCM) crashed on this data: a corrupt or unsupported file";
  return limits;
}

}  // namespace

std::vector<DicomSeriesInfo> list_dicom_series(const std::string& folder) {
  const std::string bytes = run_isolated(folder, [&] {
    ResultWriter p;
    const auto series = list_dicom_series_in_process(folder);
    p.number(series.size());
    for (const DicomSeriesInfo& s : series) {
      p.text(s.series_uid);
      p.text(s.description);
      p.text(s.modality);
      p.number(std::uint64_t(s.image_count));
    }
    return p.take();
  }, dicom_limits());
  ResultReader u(bytes);
  std::vector<DicomSeriesInfo> series(std::size_t(u.number()));
  for (DicomSeriesInfo& s : series) {
    s.series_uid = u.text();
    s.description = u.text();
    s.modality = u.text();
    s.image_count = int(u.number());
  }
  if (!u.ok()) throw IoError(folder, "the DICOM reader process sent a malformed result");
  return series;
}

Volume read_dicom(const std::string& path, const std::string& series_uid) {
  const std::string bytes = run_isolated(path, [&] {
    const Volume v = read_dicom_in_process(path, series_uid);
    ResultWriter p;
    for (int a = 0; a < 3; ++a) p.number(std::uint64_t(v.dims[std::size_t(a)]));
    for (int a = 0; a < 3; ++a) p.real(v.spacing_mm[a]);
    for (int a = 0; a < 3; ++a) p.real(v.origin_mm[a]);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) p.real(v.direction(r, c));
    for (const std::string* s : {&v.modality, &v.series_description, &v.series_uid, &v.source_format, &v.patient_name, &v.patient_id})
      p.text(*s);
    p.number(v.voxels.size());
    p.raw(v.voxels.data(), v.voxels.size() * sizeof(int16_t));
    return p.take();
  }, dicom_limits());
  ResultReader u(bytes);
  Volume v;
  for (int a = 0; a < 3; ++a) v.dims[std::size_t(a)] = int(u.number());
  for (int a = 0; a < 3; ++a) v.spacing_mm[a] = u.real();
  for (int a = 0; a < 3; ++a) v.origin_mm[a] = u.real();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) v.direction(r, c) = u.real();
  for (std::string* s : {&v.modality, &v.series_description, &v.series_uid, &v.source_format, &v.patient_name, &v.patient_id})
    *s = u.text();
  const std::uint64_t n = u.number();
  if (!u.ok() || n != v.voxel_count()) throw IoError(path, "the DICOM reader process sent a malformed result");
  v.voxels.resize(std::size_t(n));
  u.raw(v.voxels.data(), v.voxels.size() * sizeof(int16_t));
  if (!u.ok()) throw IoError(path, "the DICOM reader process sent a malformed result");
  return v;
}

}  // namespace og
