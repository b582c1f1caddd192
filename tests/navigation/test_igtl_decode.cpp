// decode_igtl_message (navigation/igtl_decode.h): messages packed by the OpenIGTLink library as
// the reference, then the bad inputs the fuzz harness (tests/fuzz/fuzz_igtl.cpp) covers.
#include <gtest/gtest.h>

#include <igtlMath.h>
#include <igtlPositionMessage.h>
#include <igtlQuaternionTrackingDataMessage.h>
#include <igtlTransformMessage.h>
#include <igtl_util.h>

#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "navigation/igtl_decode.h"

namespace {

using og::nav::decode_igtl_message;
using og::nav::IgtlOutcome;

std::vector<std::uint8_t> packed(igtl::MessageBase* msg) {
  msg->Pack();
  const auto* p = static_cast<const std::uint8_t*>(msg->GetPackPointer());
  return {p, p + msg->GetPackSize()};
}

og::nav::IgtlDecoded decode(const std::vector<std::uint8_t>& m) {
  const std::size_t n = std::min<std::size_t>(m.size(), 58);
  return decode_igtl_message({m.data(), n}, {m.data() + n, m.size() - n});
}

TEST(IgtlDecode, TransformFromTheLibrary) {
  auto msg = igtl::TransformMessage::New();
  msg->SetDeviceName("probe");
  igtl::Matrix4x4 m;
  igtl::IdentityMatrix(m);
  m[0][0] = 0; m[0][1] = -1; m[1][0] = 1; m[1][1] = 0;  // 90 deg about z
  m[0][3] = 10; m[1][3] = -20; m[2][3] = 30.5f;
  msg->SetMatrix(m);
  const auto d = decode(packed(msg));
  ASSERT_EQ(d.outcome, IgtlOutcome::Poses) << d.error;
  ASSERT_EQ(d.poses.size(), 1u);
  EXPECT_EQ(d.poses[0].first, "probe");
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) EXPECT_EQ(d.poses[0].second(r, c), static_cast<double>(m[r][c])) << r << "," << c;
}

TEST(IgtlDecode, PositionAndQtdataFromTheLibrary) {
  auto pos = igtl::PositionMessage::New();
  pos->SetDeviceName("ref");
  pos->SetPosition(1.f, 2.f, 3.f);
  const double s = std::sqrt(0.5);
  pos->SetQuaternion(0.f, 0.f, static_cast<float>(s), static_cast<float>(s));  // (ox, oy, oz, w)
  auto d = decode(packed(pos));
  ASSERT_EQ(d.outcome, IgtlOutcome::Poses) << d.error;
  const Eigen::Matrix3d R_expected = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_LT((d.poses[0].second.topLeftCorner<3, 3>() - R_expected).norm(), 1e-6);
  EXPECT_EQ(d.poses[0].second(2, 3), 3.0);

  auto qt = igtl::QuaternionTrackingDataMessage::New();
  for (const char* name : {"probe", "maxilla"}) {
    auto e = igtl::QuaternionTrackingDataElement::New();
    e->SetName(name);
    e->SetPosition(4.f, 5.f, 6.f);
    e->SetQuaternion(0.f, 0.f, 0.f, 1.f);
    qt->AddQuaternionTrackingDataElement(e);
  }
  d = decode(packed(qt));
  ASSERT_EQ(d.outcome, IgtlOutcome::Poses) << d.error;
  ASSERT_EQ(d.poses.size(), 2u);
  EXPECT_EQ(d.poses[1].first, "maxilla");
  EXPECT_EQ(d.poses[1].second(1, 3), 5.0);
}

TEST(IgtlDecode, BadBytesGetAnOutcomeNotACrash) {
  auto msg = igtl::TransformMessage::New();
  msg->SetDeviceName("probe");
  const std::vector<std::uint8_t> good = packed(msg);

  auto bad_crc = good;
  bad_crc.back() ^= 0x01;
  EXPECT_EQ(decode(bad_crc).outcome, IgtlOutcome::BadCrc);

  auto bad_version = good;
  bad_version[1] = 7;
  EXPECT_EQ(decode(bad_version).outcome, IgtlOutcome::BadVersion);

  auto short_body = good;
  short_body.pop_back();
  EXPECT_EQ(decode(short_body).outcome, IgtlOutcome::BadSize);

  EXPECT_EQ(decode({good.begin(), good.begin() + 20}).outcome, IgtlOutcome::BadSize);
  EXPECT_EQ(decode_igtl_message({}, {}).outcome, IgtlOutcome::BadSize);

  // A 2-byte POSITION body (the header says so, CRC right) is malformed, not read past its end.
  auto pos = igtl::PositionMessage::New();
  const std::vector<std::uint8_t> p = packed(pos);
  std::vector<std::uint8_t> header(p.begin(), p.begin() + 58);
  const std::vector<std::uint8_t> body{0x41, 0x42};
  header[49] = 2;
  for (int i = 42; i < 49; ++i) header[static_cast<std::size_t>(i)] = 0;
  std::vector<std::uint8_t> body_copy(body);
  const std::uint64_t crc = crc64(body_copy.data(), body_copy.size(), 0);
  for (int i = 0; i < 8; ++i) header[50 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(crc >> (8 * (7 - i)));
  const auto d = decode_igtl_message(header, body);
  EXPECT_EQ(d.outcome, IgtlOutcome::Malformed);
  EXPECT_EQ(d.error, "igtl: malformed POSITION body of 2 bytes");
  EXPECT_TRUE(d.poses.empty());
}

}  // namespace
