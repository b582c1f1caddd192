// USB-serial adapter enumeration (libusb-1.0), tty lookup through sysfs, and the plug watcher.
#include "navigation/usb_devices.h"

#include <libusb.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <system_error>
#include <tuple>

#include "engine/error.h"

namespace og::nav {

namespace fs = std::filesystem;

const std::vector<UsbSerialKind>& usb_serial_table() {
  static const std::vector<UsbSerialKind> table = {
      {0x0403, 0x6001, "FTDI FT232R/FT245R USB-serial (NDI USB converters, Polaris/Aurora)"},
      {0x0403, 0x6010, "FTDI FT2232 dual USB-serial"},
      {0x0403, 0x6011, "FTDI FT4232 quad USB-serial"},
      {0x0403, 0x6014, "FTDI FT232H USB-serial"},
      {0x0403, 0x6015, "FTDI FT-X series USB-serial"},
      {0x067b, 0x2303, "Prolific PL2303 USB-serial"},
      {0x10c4, 0xea60, "Silicon Labs CP210x USB-serial"},
      {0x1a86, 0x7523, "WCH CH340 USB-serial"},
  };
  return table;
}

std::optional<UsbSerialKind> lookup_usb_serial(std::uint16_t vendor_id, std::uint16_t product_id) {
  for (const auto& k : usb_serial_table())
    if (k.vendor_id == vendor_id && k.product_id == product_id) return k;
  return std::nullopt;
}

std::string usb_id_string(std::uint16_t vendor_id, std::uint16_t product_id) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%04x:%04x", static_cast<unsigned>(vendor_id), static_cast<unsigned>(product_id));
  return buf;
}

namespace {

// The integer in a one-line sysfs attribute file, or -1.
int read_int_file(const fs::path& p) {
  std::ifstream f(p);
  long v = -1;
  if (!(f >> v)) return -1;
  return v < 0 || v > 1000000 ? -1 : static_cast<int>(v);
}

bool starts_with(const std::string& s, std::string_view prefix) { return s.rfind(prefix, 0) == 0; }

}  // namespace

std::string find_usb_tty(const std::string& sysfs_root, int bus, int address) {
  std::error_code ec;
  const fs::path devices = fs::path(sysfs_root) / "bus" / "usb" / "devices";
  if (!fs::is_directory(devices, ec)) return "";
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(devices, ec)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  for (const auto& dev : names) {
    if (dev.find(':') != std::string::npos) continue;  // an interface, not a device
    const fs::path d = devices / dev;
    if (read_int_file(d / "busnum") != bus || read_int_file(d / "devnum") != address) continue;
    std::vector<std::string> ttys;
    for (const auto& iface : fs::directory_iterator(d, ec)) {
      const std::string in = iface.path().filename().string();
      if (!starts_with(in, dev + ":") || !fs::is_directory(iface.path(), ec)) continue;
      for (const auto& e : fs::directory_iterator(iface.path(), ec)) {
        const std::string n = e.path().filename().string();
        if (starts_with(n, "ttyUSB")) ttys.push_back(n);
      }
      if (fs::is_directory(iface.path() / "tty", ec))
        for (const auto& e : fs::directory_iterator(iface.path() / "tty", ec)) {
          const std::string n = e.path().filename().string();
          if (starts_with(n, "ttyACM") || starts_with(n, "ttyUSB")) ttys.push_back(n);
        }
    }
    if (ttys.empty()) return "";
    std::sort(ttys.begin(), ttys.end());
    return "/dev/" + ttys.front();
  }
  return "";
}

namespace {

std::string usb_error(const char* what, int rc) {
  return std::string(what).append(" failed: ").append(libusb_error_name(rc))
      .append(" (no USB bus visible, or no permission on /dev/bus/usb?)");
}

// The tabled device `dev`, or nullopt.
std::optional<UsbDevice> describe(libusb_device* dev) {
  libusb_device_descriptor desc{};
  if (libusb_get_device_descriptor(dev, &desc) != 0) return std::nullopt;
  const auto kind = lookup_usb_serial(desc.idVendor, desc.idProduct);
  if (!kind) return std::nullopt;
  UsbDevice d;
  d.bus = libusb_get_bus_number(dev);
  d.address = libusb_get_device_address(dev);
  d.vendor_id = desc.idVendor;
  d.product_id = desc.idProduct;
  d.description = std::string(kind->description);
  return d;
}

std::vector<UsbDevice> enumerate(libusb_context* ctx) {
  libusb_device** list = nullptr;
  const ssize_t n = libusb_get_device_list(ctx, &list);
  if (n < 0) throw og::IoError("libusb", usb_error("libusb_get_device_list", static_cast<int>(n)));
  std::vector<UsbDevice> out;
  for (ssize_t i = 0; i < n; ++i)
    if (auto d = describe(list[i])) {
      d->tty = find_usb_tty("/sys", d->bus, d->address);
      out.push_back(std::move(*d));
    }
  libusb_free_device_list(list, 1);
  std::sort(out.begin(), out.end(), [](const UsbDevice& a, const UsbDevice& b) {
    return std::tie(a.bus, a.address) < std::tie(b.bus, b.address);
  });
  return out;
}

libusb_context* init_context() {
  libusb_context* ctx = nullptr;
  const int rc = libusb_init(&ctx);
  if (rc != 0) throw og::IoError("libusb", usb_error("libusb_init", rc));
  return ctx;
}

}  // namespace

std::vector<UsbDevice> list_usb_serial_devices() {
  libusb_context* ctx = init_context();
  try {
    auto out = enumerate(ctx);
    libusb_exit(ctx);
    return out;
  } catch (...) {
    libusb_exit(ctx);
    throw;
  }
}

struct UsbWatcher::Impl {
  libusb_context* ctx = nullptr;
  std::function<void(const UsbEvent&)> on_event;
  int poll_ms = 1000;
  std::atomic<bool> stop{false};
  std::map<std::pair<int, int>, UsbDevice> present;  // by (bus, address); watcher thread only
  mutable std::mutex error_mutex;
  std::string error;

  void set_error(std::string e) {
    std::lock_guard<std::mutex> lock(error_mutex);
    error = std::move(e);
  }
  void emit(bool plugged, const UsbDevice& d) {
    if (on_event) on_event(UsbEvent{plugged, d});
  }

  static int LIBUSB_CALL hotplug_cb(libusb_context*, libusb_device* dev, libusb_hotplug_event event, void* user) {
    auto* self = static_cast<Impl*>(user);
    const std::pair<int, int> key{libusb_get_bus_number(dev), libusb_get_device_address(dev)};
    if (event == LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED) {
      if (auto d = describe(dev)) {
        d->tty = find_usb_tty("/sys", d->bus, d->address);
        self->present[key] = *d;
        self->emit(true, *d);
      }
    } else if (event == LIBUSB_HOTPLUG_EVENT_DEVICE_LEFT) {
      const auto it = self->present.find(key);
      if (it != self->present.end()) {
        const UsbDevice d = it->second;
        self->present.erase(it);
        self->emit(false, d);
      }
    }
    return 0;  // stay registered
  }

  void run_hotplug() {
    libusb_hotplug_callback_handle handle{};
    const int rc = libusb_hotplug_register_callback(
        ctx, LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED | LIBUSB_HOTPLUG_EVENT_DEVICE_LEFT, LIBUSB_HOTPLUG_ENUMERATE,
        LIBUSB_HOTPLUG_MATCH_ANY, LIBUSB_HOTPLUG_MATCH_ANY, LIBUSB_HOTPLUG_MATCH_ANY, &Impl::hotplug_cb, this, &handle);
    if (rc != LIBUSB_SUCCESS) {
      set_error(usb_error("libusb_hotplug_register_callback", rc));
      run_polling();
      return;
    }
    while (!stop.load(std::memory_order_acquire)) {
      timeval tv{0, 100000};
      const int e = libusb_handle_events_timeout_completed(ctx, &tv, nullptr);
      if (e != 0 && e != LIBUSB_ERROR_INTERRUPTED) set_error(usb_error("libusb_handle_events", e));
    }
    libusb_hotplug_deregister_callback(ctx, handle);
  }

  void run_polling() {
    while (!stop.load(std::memory_order_acquire)) {
      try {
        std::map<std::pair<int, int>, UsbDevice> now;
        for (auto& d : enumerate(ctx)) now[{d.bus, d.address}] = d;
        for (const auto& [k, d] : present)
          if (!now.count(k) || now[k].vendor_id != d.vendor_id || now[k].product_id != d.product_id) emit(false, d);
        for (const auto& [k, d] : now) {
          const auto it = present.find(k);
          if (it == present.end() || it->second.vendor_id != d.vendor_id || it->second.product_id != d.product_id) emit(true, d);
        }
        present = std::move(now);
      } catch (const std::exception& e) {
        set_error(e.what());
      }
      for (int waited = 0; waited < poll_ms && !stop.load(std::memory_order_acquire); waited += 20)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
};

UsbWatcher::UsbWatcher(std::function<void(const UsbEvent&)> on_event, int poll_ms) : impl_(std::make_unique<Impl>()) {
  if (poll_ms < 20 || poll_ms > 600000)
    throw og::ArgumentError("USB watcher: poll interval must be 20..600000 ms, got " + std::to_string(poll_ms));
  impl_->on_event = std::move(on_event);
  impl_->poll_ms = poll_ms;
  impl_->ctx = init_context();
  hotplug_ = libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG) != 0;
  Impl* impl = impl_.get();
  const bool hp = hotplug_;
  try {
    thread_ = std::thread([impl, hp] { hp ? impl->run_hotplug() : impl->run_polling(); });
  } catch (...) {
    libusb_exit(impl_->ctx);
    throw;
  }
}

UsbWatcher::~UsbWatcher() {
  impl_->stop.store(true, std::memory_order_release);
  if (thread_.joinable()) thread_.join();
  libusb_exit(impl_->ctx);
}

std::string UsbWatcher::last_error() const {
  std::lock_guard<std::mutex> lock(impl_->error_mutex);
  return impl_->error;
}

}  // namespace og::nav
