// The DICOM structure walk (dicom_internal.h): tags and lengths only, before GDCM sees a file.
#include "dicom_internal.h"

namespace og::dicom {

namespace {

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

}  // namespace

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

}  // namespace og::dicom
