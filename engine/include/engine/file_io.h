#pragma once
// Whole-file reading, and writing a file so that it is either replaced whole or left as it was, even if the program or the
// machine stops half-way: the bytes go to a temporary file in the target's folder (so the rename
// stays on one file system), which is fsynced and renamed over the target; the folder is then
// fsynced so the rename itself is durable.
#include <cstddef>
#include <string>
#include <string_view>

namespace og {

/// The whole contents of a regular file. Throws og::IoError(path, problem): "is a folder, not a
/// file", "cannot open (<reason>)", "read failed".
std::string read_whole_file(const std::string& path);

/// Writes `size` bytes from `data` to `path`, atomically as above.
///
/// - The temporary file is named ".<file name>.tmp-XXXXXX" next to `path`; it is removed on any
///   failure, so a failed write leaves neither a partial target nor a stray temporary file.
/// - A file being replaced keeps its permission bits; a new file gets 0644.
/// - `path` may be a bare file name (the current folder is used). A symbolic link at `path` is
///   replaced by the new file, not followed. A folder, device, FIFO or socket at `path` is never
///   replaced: that throws.
/// - Throws og::IoError(path, problem) where problem names what went wrong and the system's reason,
///   e.g. "cannot create a file in folder '/x' (No such file or directory)" or
///   "disk full while writing (No space left on device)".
///
/// Safe to call from several threads, also for the same path (the last rename wins).
void write_file_atomic(const std::string& path, const void* data, size_t size);

inline void write_file_atomic(const std::string& path, std::string_view bytes) {
  write_file_atomic(path, bytes.data(), bytes.size());
}

}  // namespace og
