#!/usr/bin/env bash
# Installs the Debian 12 packages OrthoGuide needs to build, test and run.
# Idempotent: packages already present are left alone. Run as root.
#   tools/install-deps.sh          build + test dependencies
#   tools/install-deps.sh --bench  also the reference libraries the benchmarks compare against (VTK, FCL, CGAL)
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build ccache pkg-config git ca-certificates
  # fuzzing (tools/fuzz.sh, docs/bad-input.md): clang with libFuzzer and the sanitizer runtimes
  clang libclang-rt-14-dev
  # engine (not libgdcm-tools: its pvrg-jpeg makes GDCM write the pixel data of a JPEG it cannot
  # decode to /tmp and run pvrg-jpeg on it through system(); docs/safety.md)
  zlib1g-dev libgdcm-dev libeigen3-dev libmeshoptimizer-dev libtinygltf-dev libstb-dev
  nlohmann-json3-dev libembree-dev
  # natural head position: OpenCV (marker detection, calibration, the solvePnP reference), EXIF
  libopencv-dev libexif-dev
  # navigation: OpenIGTLink (the client; its example servers are built for the tests), libusb (USB devices)
  libopenigtlink-dev openigtlink-examples libusb-1.0-0-dev
  # renderer and window: GL through libepoxy, GLM for its GPU-side types and uniforms, EGL/Mesa (llvmpipe) for headless, GLFW, Dear ImGui, fonts
  libepoxy-dev libglfw3-dev libglm-dev libimgui-dev libegl1 libegl-mesa0 libgl1 libopengl0 libgl1-mesa-dri fonts-dejavu-core
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  # independent reference writers/readers used by the tests
  python3 python3-pydicom python3-numpy python3-nibabel
  # the window backend's smoke test: a virtual X display, input and screenshots
  xvfb x11-utils xdotool imagemagick
)
if [[ "${1:-}" == "--bench" ]]; then
  packages+=(libvtk9-dev libfcl-dev libcgal-dev)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [[ ${#missing[@]} -eq 0 ]]; then
  echo "install-deps: all ${#packages[@]} packages already installed"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
SUDO=""
[[ $(id -u) -eq 0 ]] || SUDO="sudo"
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
