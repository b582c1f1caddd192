// Mesh files by extension: read_mesh / write_mesh dispatch to the formats (one a file:
// mesh_stl.cpp, mesh_ply.cpp, mesh_obj.cpp, mesh_glb.cpp; shared helpers in mesh_io_internal.h).
#include "engine/mesh_io.h"

#include <cctype>
#include <filesystem>
#include <string>

#include "engine/error.h"

namespace og {
namespace {

// ------------------------------------------------------------------------------------------------
// Extension dispatch

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}


}  // namespace

Mesh read_mesh(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".glb") return read_glb(path);
  if (ext == ".stl") return read_stl(path);
  if (ext == ".ply") return read_ply(path);
  if (ext == ".obj") return read_obj(path);
  throw ArgumentError(path + ": unknown mesh file extension '" + ext + "' for reading (expected .stl, .ply, .obj or .glb)");
}

void write_mesh(const Mesh& mesh, const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".stl") return write_stl(mesh, path);
  if (ext == ".ply") return write_ply(mesh, path);
  if (ext == ".glb") return write_glb(mesh, path, std::filesystem::path(path).stem().string());
  throw ArgumentError(path + ": unknown mesh file extension '" + ext + "' for writing (expected .stl, .ply or .glb)");
}


}  // namespace og
