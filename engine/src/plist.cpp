#include "engine/plist.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

namespace og {

const PlistValue* PlistValue::find(const std::string& key) const {
  const auto* d = std::get_if<PlistDict>(&v);
  if (!d) return nullptr;
  auto it = d->find(key);
  return it == d->end() ? nullptr : &it->second;
}

double PlistValue::number() const {
  if (const auto* i = std::get_if<long long>(&v)) return double(*i);
  if (const auto* r = std::get_if<double>(&v)) return *r;
  throw std::invalid_argument("plist value is not a number");
}

namespace {

class Parser {
 public:
  explicit Parser(const std::string& t) : s_(t) {}

  PlistValue document() {
    skip_misc();
    expect_open("plist");
    skip_ws();
    PlistValue v = value(0);
    skip_ws();
    expect_close("plist");
    skip_misc();
    if (p_ != s_.size()) fail("unexpected content after </plist>");
    return v;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw std::invalid_argument("plist: " + what + " at byte " + std::to_string(p_));
  }
  bool starts(const char* lit) const { return s_.compare(p_, std::char_traits<char>::length(lit), lit) == 0; }
  void skip_ws() {
    while (p_ < s_.size() && (s_[p_] == ' ' || s_[p_] == '\t' || s_[p_] == '\n' || s_[p_] == '\r')) ++p_;
  }
  // Whitespace, the XML declaration, DOCTYPE and comments.
  void skip_misc() {
    for (;;) {
      skip_ws();
      if (starts("<?")) {
        size_t e = s_.find("?>", p_);
        if (e == std::string::npos) fail("unterminated <?...?>");
        p_ = e + 2;
      } else if (starts("<!--")) {
        size_t e = s_.find("-->", p_);
        if (e == std::string::npos) fail("unterminated comment");
        p_ = e + 3;
      } else if (starts("<!DOCTYPE")) {
        size_t e = s_.find('>', p_);
        if (e == std::string::npos) fail("unterminated DOCTYPE");
        p_ = e + 1;
      } else {
        return;
      }
    }
  }
  // Reads "<name ...>" or "<name/>"; returns the name and whether it was self-closing.
  std::string open_tag(bool& self_closing) {
    skip_misc();
    if (p_ >= s_.size() || s_[p_] != '<' || starts("</")) fail("expected an element");
    size_t e = s_.find('>', p_);
    if (e == std::string::npos) fail("unterminated tag");
    std::string inner = s_.substr(p_ + 1, e - p_ - 1);
    p_ = e + 1;
    self_closing = !inner.empty() && inner.back() == '/';
    if (self_closing) inner.pop_back();
    size_t sp = inner.find_first_of(" \t\r\n");
    std::string name = inner.substr(0, sp);
    if (name.empty()) fail("empty tag name");
    return name;
  }
  void expect_open(const std::string& name) {
    bool sc = false;
    std::string n = open_tag(sc);
    if (n != name || sc) fail("expected <" + name + ">");
  }
  void expect_close(const std::string& name) {
    skip_misc();
    const std::string tag = "</" + name + ">";
    if (!starts(tag.c_str())) fail("expected " + tag);
    p_ += tag.size();
  }
  // Character data up to the next '<', with entities decoded.
  std::string text() {
    std::string out;
    while (p_ < s_.size() && s_[p_] != '<') {
      if (s_[p_] == '&') {
        size_t e = s_.find(';', p_);
        if (e == std::string::npos || e - p_ > 10) fail("bad entity");
        std::string ent = s_.substr(p_ + 1, e - p_ - 1);
        p_ = e + 1;
        if (ent == "amp") out += '&';
        else if (ent == "lt") out += '<';
        else if (ent == "gt") out += '>';
        else if (ent == "quot") out += '"';
        else if (ent == "apos") out += '\'';
        else if (ent.size() > 1 && ent[0] == '#') {
          long code = ent[1] == 'x' ? std::strtol(ent.c_str() + 2, nullptr, 16) : std::strtol(ent.c_str() + 1, nullptr, 10);
          if (code <= 0 || code > 0x10FFFF) fail("bad character reference");
          append_utf8(out, static_cast<unsigned long>(code));
        } else {
          fail("unknown entity &" + ent + ";");
        }
      } else {
        out += s_[p_++];
      }
    }
    if (p_ >= s_.size()) fail("unexpected end of document");
    return out;
  }
  static void append_utf8(std::string& out, unsigned long c) {
    if (c < 0x80) {
      out += char(c);
    } else if (c < 0x800) {
      out += char(0xC0 | (c >> 6));
      out += char(0x80 | (c & 0x3F));
    } else if (c < 0x10000) {
      out += char(0xE0 | (c >> 12));
      out += char(0x80 | ((c >> 6) & 0x3F));
      out += char(0x80 | (c & 0x3F));
    } else {
      out += char(0xF0 | (c >> 18));
      out += char(0x80 | ((c >> 12) & 0x3F));
      out += char(0x80 | ((c >> 6) & 0x3F));
      out += char(0x80 | (c & 0x3F));
    }
  }

  PlistValue value(int depth) {
    if (depth > 64) fail("nesting too deep");
    bool sc = false;
    const std::string tag = open_tag(sc);
    PlistValue out;
    if (tag == "true" || tag == "false") {
      if (!sc) expect_close(tag);
      out.v = (tag == "true");
      return out;
    }
    if (tag == "dict") {
      PlistDict d;
      if (!sc) {
        for (;;) {
          skip_misc();
          if (starts("</dict>")) break;
          expect_open("key");
          std::string key = text();
          expect_close("key");
          d[key] = value(depth + 1);
        }
        expect_close("dict");
      }
      out.v = std::move(d);
      return out;
    }
    if (tag == "array") {
      PlistArray a;
      if (!sc) {
        for (;;) {
          skip_misc();
          if (starts("</array>")) break;
          a.push_back(value(depth + 1));
        }
        expect_close("array");
      }
      out.v = std::move(a);
      return out;
    }
    if (tag == "string" || tag == "date" || tag == "data") {
      out.v = sc ? std::string() : text();
      if (!sc) expect_close(tag);
      return out;
    }
    if (tag == "integer" || tag == "real") {
      if (sc) fail("empty <" + tag + ">");
      std::string t = text();
      expect_close(tag);
      const char* b = t.c_str();
      while (*b == ' ' || *b == '\n' || *b == '\t' || *b == '\r') ++b;
      char* end = nullptr;
      errno = 0;
      if (tag == "integer") {
        long long i = std::strtoll(b, &end, 10);
        if (end == b || errno == ERANGE) fail("bad integer '" + t + "'");
        out.v = i;
      } else {
        double r = std::strtod(b, &end);
        if (end == b) fail("bad real '" + t + "'");
        out.v = r;
      }
      while (*end == ' ' || *end == '\n' || *end == '\t' || *end == '\r') ++end;
      if (*end != '\0') fail("trailing characters in <" + tag + ">");
      return out;
    }
    fail("unknown element <" + tag + ">");
  }

  const std::string& s_;
  size_t p_ = 0;
};

}  // namespace

PlistValue parse_xml_plist(const std::string& text) { return Parser(text).document(); }

}  // namespace og
