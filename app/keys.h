#pragma once
// Key codes as Dear ImGui 1.86 sees them (io.KeysDown is indexed by the platform backend's codes;
// these are GLFW's, which the headless driver uses too). Printable keys are their ASCII capitals.
namespace og::app::keys {
constexpr int kEscape = 256, kEnter = 257, kBackspace = 259, kDelete = 261, kKpEnter = 335, kRight = 262, kLeft = 263, kDown = 264, kUp = 265;
constexpr int kPageUp = 266, kPageDown = 267;
constexpr int kHome = 268, kF1 = 290, kMinus = 45, kEqual = 61, kKpSubtract = 333, kKpAdd = 334;
constexpr int kLeftShift = 340, kLeftControl = 341, kLeftBracket = 91, kRightBracket = 93;
}  // namespace og::app::keys
