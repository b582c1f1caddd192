#pragma once
// A most-recently-used list of paths (the window's recent cases): a text file of one path per
// line, newest first. Blank lines, surrounding spaces and repeats are dropped when read, so a
// damaged or hand-edited file never stops the program; paths are kept as written.
#include <cstddef>
#include <string>
#include <vector>

namespace og {

/// The paths of `text`, newest first: trimmed, blank lines and repeats dropped, at most `max`.
std::vector<std::string> parse_recent_files(const std::string& text, std::size_t max = 8);
/// The file's text: one path per line. Throws og::ArgumentError on a path holding a line break.
std::string format_recent_files(const std::vector<std::string>& paths);
/// `list` with `path` first (moved up when it was there), at most `max` long.
std::vector<std::string> with_recent_file(std::vector<std::string> list, const std::string& path, std::size_t max = 8);

}  // namespace og
