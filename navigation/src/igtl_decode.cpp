// OpenIGTLink message decoding, shared by IgtlClient and the fuzz harness (tests/fuzz).
#include "navigation/igtl_decode.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "igtl_wire.h"

namespace og::nav {

namespace {

Eigen::Matrix4d quaternion_pose(const float* p, const float* q) {
  // OpenIGTLink order: (ox, oy, oz, w); normalised here (a rotation even if the sender rounds).
  Eigen::Quaterniond quat(q[3], q[0], q[1], q[2]);
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  if (quat.norm() > 0) T.topLeftCorner<3, 3>() = quat.normalized().toRotationMatrix();
  T(0, 3) = p[0];
  T(1, 3) = p[1];
  T(2, 3) = p[2];
  return T;
}

/// TRANSFORM / TDATA: R11 R21 R31 R12 R22 R32 R13 R23 R33 TX TY TZ (columns, then translation).
Eigen::Matrix4d transform_pose(const float* m) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) T(r, c) = m[3 * c + r];
  for (int r = 0; r < 3; ++r) T(r, 3) = m[9 + r];
  return T;
}

void read_floats(const std::uint8_t* p, float* out, int n) {
  for (int i = 0; i < n; ++i) out[i] = igtl_wire::get_f32(p + 4 * i);
}

}  // namespace

IgtlDecoded decode_igtl_message(std::span<const std::uint8_t> header, std::span<const std::uint8_t> body) {
  IgtlDecoded d;
  if (header.size() != igtl_wire::kHeaderBytes) {
    d.outcome = IgtlOutcome::BadSize;
    d.error = std::string("igtl: header of ").append(std::to_string(header.size())).append(" bytes (needs 58)");
    return d;
  }
  const igtl_wire::Header h = igtl_wire::parse_header(header.data());
  d.type = h.type;
  d.device = h.device;
  d.time_s = h.time_s;
  if (h.version != 1 && h.version != 2) {
    d.outcome = IgtlOutcome::BadVersion;
    d.error = std::string("igtl: header version ").append(std::to_string(h.version)).append(" (garbage on the stream); reconnecting");
    return d;
  }
  if (h.body_size != body.size()) {
    d.outcome = IgtlOutcome::BadSize;
    d.error = std::string("igtl: ").append(h.type).append(" header says ").append(std::to_string(h.body_size)).append(" body bytes, got ").append(std::to_string(body.size()));
    return d;
  }
  // crc64 takes a non-const pointer and does not write through it.
  auto* body_ptr = const_cast<std::uint8_t*>(body.data());
  if (!body.empty() && crc64(body_ptr, body.size(), 0) != h.crc) {
    d.outcome = IgtlOutcome::BadCrc;
    d.error = std::string("igtl: bad CRC in a ").append(h.type).append(" message from ").append(h.device);
    return d;
  }
  // Content: v1 = the body; v2 = after the extended header, before the metadata.
  const std::uint8_t* content = body.data();
  std::uint64_t size = body.size();
  if (h.version == 2) {
    const auto ext = igtl_wire::parse_extended(body.data(), body.size());
    if (!ext) {
      d.outcome = IgtlOutcome::BadExtended;
      d.error = std::string("igtl: malformed extended header in a ").append(h.type).append(" message");
      return d;
    }
    content += ext->header_size;
    size = ext->content_size;
    d.version2 = true;
  }
  const std::string& type = h.type;
  bool malformed = false;
  if (type == "TRANSFORM") {
    if (size < 48) malformed = true;
    else {
      float m[12];
      read_floats(content, m, 12);
      d.poses.emplace_back(h.device, transform_pose(m));
    }
  } else if (type == "POSITION") {
    if (size != 12 && size != 24 && size != 28) malformed = true;
    else {
      float v[7] = {0, 0, 0, 0, 0, 0, 1};
      read_floats(content, v, static_cast<int>(size / 4));
      if (size == 24) v[6] = std::sqrt(std::max(0.0f, 1.0f - v[3] * v[3] - v[4] * v[4] - v[5] * v[5]));
      d.poses.emplace_back(h.device, quaternion_pose(v, v + 3));
    }
  } else if (type == "QTDATA" || type == "TDATA") {
    const std::uint64_t elem = type == "QTDATA" ? 50 : 70;
    if (size % elem != 0) malformed = true;
    else {
      for (std::uint64_t off = 0; off < size; off += elem) {
        const std::uint8_t* e = content + off;
        std::string name(reinterpret_cast<const char*>(e), strnlen(reinterpret_cast<const char*>(e), 20));
        float v[12];
        read_floats(e + 22, v, type == "QTDATA" ? 7 : 12);
        d.poses.emplace_back(std::move(name), type == "QTDATA" ? quaternion_pose(v, v + 3) : transform_pose(v));
      }
    }
  } else {
    d.outcome = IgtlOutcome::Ignored;
    return d;
  }
  if (malformed) {
    d.outcome = IgtlOutcome::Malformed;
    d.error = std::string("igtl: malformed ").append(type).append(" body of ").append(std::to_string(size)).append(" bytes");
    d.poses.clear();
    return d;
  }
  d.outcome = IgtlOutcome::Poses;
  return d;
}

}  // namespace og::nav
