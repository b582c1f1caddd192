#pragma once
// USB-serial adapters that trackers are attached through (libusb-1.0): enumeration with each
// adapter's tty found through sysfs, and a watcher reporting plug / unplug events. Northern
// Digital's own USB vendor id could not be confirmed, so NDI's USB converters are matched through
// the FTDI ids they are built on.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

namespace og::nav {

/// One known USB-serial chip: vendor:product and a description.
struct UsbSerialKind {
  /// USB vendor id.
  std::uint16_t vendor_id;
  /// USB product id.
  std::uint16_t product_id;
  /// Human-readable description, e.g. "FTDI FT232R USB-serial".
  std::string_view description;
};

/// The table of USB-serial adapters trackers are attached with.
const std::vector<UsbSerialKind>& usb_serial_table();

/// The table entry for vendor:product, or nullopt when it is not a known tracker adapter.
std::optional<UsbSerialKind> lookup_usb_serial(std::uint16_t vendor_id, std::uint16_t product_id);

/// A connected USB-serial adapter.
struct UsbDevice {
  /// USB bus number.
  int bus = 0;
  /// Device address on the bus.
  int address = 0;
  /// USB vendor id.
  std::uint16_t vendor_id = 0;
  /// USB product id.
  std::uint16_t product_id = 0;
  /// The table's description.
  std::string description;
  /// Its serial device ("/dev/ttyUSB0", "/dev/ttyACM0"), empty when none is bound (yet).
  std::string tty;
};

/// "vvvv:pppp" in lower-case hex.
std::string usb_id_string(std::uint16_t vendor_id, std::uint16_t product_id);

/// The tty of the USB device at bus:address from the sysfs tree under `sysfs_root` ("/sys"):
/// finds <root>/bus/usb/devices/<dev> whose busnum and devnum files match, then a ttyUSB* entry
/// in one of its interface folders <dev>:C.I/ (or ttyACM* in <dev>:C.I/tty/). Returns
/// "/dev/<name>" (the first in name order), or "" when none is found or the tree is absent.
std::string find_usb_tty(const std::string& sysfs_root, int bus, int address);

/// The connected USB devices in the table, with their ttys (from /sys). Throws og::IoError("libusb",
/// problem) when libusb cannot be initialised or the device list cannot be read (no USB bus, no
/// permission); never crashes.
std::vector<UsbDevice> list_usb_serial_devices();

/// A plug or unplug of a tabled adapter.
struct UsbEvent {
  /// True for arrival, false for removal.
  bool plugged = true;
  /// The device (on removal, as it was seen when it arrived; tty may be empty at arrival).
  UsbDevice device;
};

/// Watches for tabled adapters coming and going on its own thread: libusb hotplug callbacks where
/// supported, otherwise enumeration every `poll_ms`. Devices present at start are reported as
/// plugged. The callback runs on the watcher's thread.
class UsbWatcher {
 public:
  /// Starts watching. Throws og::IoError("libusb", problem) when libusb cannot be initialised.
  explicit UsbWatcher(std::function<void(const UsbEvent&)> on_event, int poll_ms = 1000);
  /// Stops the thread (within about 100 ms or one poll) and releases libusb.
  ~UsbWatcher();
  UsbWatcher(const UsbWatcher&) = delete;
  UsbWatcher& operator=(const UsbWatcher&) = delete;
  /// True when libusb hotplug callbacks are used, false when polling.
  bool uses_hotplug() const noexcept { return hotplug_; }
  /// The last error the thread met (enumeration failure while polling), empty if none.
  std::string last_error() const;

  /// Internal state (libusb context and bookkeeping), defined in usb_devices.cpp.
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
  bool hotplug_ = false;
  std::thread thread_;
};

}  // namespace og::nav
