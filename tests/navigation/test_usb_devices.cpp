// USB-serial adapters: the table, the sysfs walk on a fake tree, and enumeration in whatever
// environment the test runs in (no USB bus in a container: an empty list or og::IoError only).
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "../engine/test_support.h"
#include "engine/error.h"
#include "navigation/usb_devices.h"

namespace {

namespace fs = std::filesystem;

TEST(UsbDevices, TableHasTheTrackerAdaptersAndOnlyThem) {
  const std::pair<std::uint16_t, std::uint16_t> known[] = {{0x0403, 0x6001}, {0x0403, 0x6010}, {0x0403, 0x6011},
                                                          {0x0403, 0x6014}, {0x0403, 0x6015}, {0x067b, 0x2303},
                                                          {0x10c4, 0xea60}, {0x1a86, 0x7523}};
  for (const auto& [v, p] : known) {
    const auto k = og::nav::lookup_usb_serial(v, p);
    ASSERT_TRUE(k.has_value()) << og::nav::usb_id_string(v, p);
    EXPECT_EQ(k->vendor_id, v);
    EXPECT_EQ(k->product_id, p);
    EXPECT_FALSE(k->description.empty());
  }
  EXPECT_EQ(og::nav::usb_serial_table().size(), std::size(known));
  EXPECT_FALSE(og::nav::lookup_usb_serial(0x046d, 0xc52b).has_value());  // a Logitech receiver
  EXPECT_FALSE(og::nav::lookup_usb_serial(0x0403, 0x6002).has_value());
  EXPECT_FALSE(og::nav::lookup_usb_serial(0x6001, 0x0403).has_value());  // swapped
  EXPECT_NE(og::nav::lookup_usb_serial(0x10c4, 0xea60)->description.find("CP210"), std::string_view::npos);
  EXPECT_EQ(og::nav::usb_id_string(0x067b, 0x2303), "067b:2303");
  EXPECT_EQ(og::nav::usb_id_string(0x10c4, 0xEA60), "10c4:ea60");
}

void put(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

// A fake /sys: 1-1.2 (bus 1 dev 5) FTDI with ttyUSB3 in its interface; 2-1 (bus 2 dev 5) an ACM
// device with tty/ttyACM0; 1-3 (bus 1 dev 7) with no tty; the root hub "usb1" (bus 1 dev 1).
fs::path fake_sysfs(const og::test::TempFolder& dir) {
  const fs::path dev = dir.path() / "sys" / "bus" / "usb" / "devices";
  put(dev / "usb1" / "busnum", "1\n");
  put(dev / "usb1" / "devnum", "1\n");
  put(dev / "1-1.2" / "busnum", "1\n");
  put(dev / "1-1.2" / "devnum", "5\n");
  fs::create_directories(dev / "1-1.2" / "1-1.2:1.0" / "ttyUSB3");
  fs::create_directories(dev / "1-1.2" / "power");
  put(dev / "2-1" / "busnum", "2\n");
  put(dev / "2-1" / "devnum", "5\n");
  fs::create_directories(dev / "2-1" / "2-1:1.0");
  fs::create_directories(dev / "2-1" / "2-1:1.1" / "tty" / "ttyACM0");
  put(dev / "1-3" / "busnum", "1\n");
  put(dev / "1-3" / "devnum", "7\n");
  fs::create_directories(dev / "1-3" / "1-3:1.0");
  fs::create_directories(dev / "1-1.2:1.0");  // interfaces also appear at top level: skipped
  return dir.path() / "sys";
}

TEST(UsbDevices, SysfsWalkFindsTheTty) {
  og::test::TempFolder dir;
  const std::string root = fake_sysfs(dir).string();
  EXPECT_EQ(og::nav::find_usb_tty(root, 1, 5), "/dev/ttyUSB3");
  EXPECT_EQ(og::nav::find_usb_tty(root, 2, 5), "/dev/ttyACM0");
  EXPECT_EQ(og::nav::find_usb_tty(root, 1, 7), "");   // no tty bound
  EXPECT_EQ(og::nav::find_usb_tty(root, 1, 1), "");   // hub
  EXPECT_EQ(og::nav::find_usb_tty(root, 3, 5), "");   // no such device
  EXPECT_EQ(og::nav::find_usb_tty(dir.file("nothing"), 1, 5), "");
}

TEST(UsbDevices, EnumerationReturnsAListOrAClearError) {
  try {
    const auto devs = og::nav::list_usb_serial_devices();
    for (const auto& d : devs) {
      EXPECT_TRUE(og::nav::lookup_usb_serial(d.vendor_id, d.product_id).has_value());
      EXPECT_FALSE(d.description.empty());
      EXPECT_GT(d.bus, 0);
    }
  } catch (const og::IoError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind("libusb: ", 0), 0u) << m;
  }
}

TEST(UsbDevices, WatcherStartsAndStopsOrReportsAClearError) {
  std::atomic<int> events{0};
  try {
    og::nav::UsbWatcher w([&](const og::nav::UsbEvent&) { ++events; }, 50);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  } catch (const og::IoError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("libusb: ", 0), 0u) << e.what();
  }
  EXPECT_GE(events.load(), 0);
  EXPECT_THROW(og::nav::UsbWatcher([](const og::nav::UsbEvent&) {}, 5), og::ArgumentError);
}

}  // namespace
