// glTF 2.0 binary scenes: several meshes, a node tree, keyframe animations (see gltf_scene.h).
#include "engine/gltf_scene.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "engine/error.h"
#include "engine/file_io.h"

// tinygltf is third-party code: keep its warnings out of ours. Its implementation is compiled in
// mesh_io.cpp (with the same two macros); only the declarations are included here.
#include "tinygltf_include.h"

namespace og {
namespace {

// glTF buffers are little-endian.
void append_u32(std::string& out, uint32_t v) {
  const char b[4] = {static_cast<char>(v & 0xffu), static_cast<char>((v >> 8) & 0xffu), static_cast<char>((v >> 16) & 0xffu),
                     static_cast<char>((v >> 24) & 0xffu)};
  out.append(b, 4);
}

void append_f32(std::string& out, double v) {
  const float f = static_cast<float>(v);
  uint32_t bits = 0;
  std::memcpy(&bits, &f, 4);
  append_u32(out, bits);
}

bool unit_quaternion(const Eigen::Quaterniond& q) {
  return q.coeffs().allFinite() && std::abs(q.norm() - 1.0) <= 1e-6;
}

// Builds the tinygltf model; every check happens before anything is written.
class Builder {
 public:
  Builder(const GltfScene& scene, const std::string& path) : s_(scene), path_(path) {}

  tinygltf::Model build() {
    check();
    model_.asset.version = "2.0";
    model_.asset.generator = "OrthoGuide";
    if (!s_.asset_extras.empty()) {
      tinygltf::Value::Object extras;
      for (const auto& [k, v] : s_.asset_extras) extras[k] = tinygltf::Value(v);
      model_.asset.extras = tinygltf::Value(std::move(extras));
    }
    for (const GltfSceneMesh& m : s_.meshes) add_mesh(m);
    add_nodes();
    for (const GltfAnimation& a : s_.animations) add_animation(a);
    if (!data_.empty()) {
      tinygltf::Buffer buffer;
      buffer.data.assign(data_.begin(), data_.end());
      model_.buffers.push_back(std::move(buffer));
    }
    return std::move(model_);
  }

 private:
  [[noreturn]] void fail(const std::string& what) const { throw ArgumentError(std::string(path_).append(": ").append(what)); }

  void check() const {
    const int n_meshes = static_cast<int>(s_.meshes.size());
    const int n_nodes = static_cast<int>(s_.nodes.size());
    for (size_t i = 0; i < s_.meshes.size(); ++i) {
      const GltfSceneMesh& m = s_.meshes[i];
      const std::string what = std::string("mesh ").append(std::to_string(i)).append(" '").append(m.name).append("'");
      if (!m.mesh || m.mesh->triangles.empty()) fail(std::string(what).append(" has no triangles"));
      const size_t nv = m.mesh->positions_mm.size();
      if (nv > std::numeric_limits<uint32_t>::max()) fail(std::string(what).append(" has too many vertices"));
      if (!m.mesh->normals.empty() && m.mesh->normals.size() != nv)
        fail(std::string(what).append(" has ").append(std::to_string(m.mesh->normals.size())).append(" normals for ").append(
            std::to_string(nv)).append(" vertices"));
      for (const auto& t : m.mesh->triangles)
        for (uint32_t v : t)
          if (v >= nv) fail(std::string(what).append(" refers to vertex ").append(std::to_string(v)).append(" of ").append(std::to_string(nv)));
      for (const Eigen::Vector3f& p : m.mesh->positions_mm)
        if (!p.allFinite()) fail(std::string(what).append(" has a non-finite vertex"));
      for (int c = 0; c < 4; ++c)
        if (!(m.rgba[c] >= 0.0f && m.rgba[c] <= 1.0f)) fail(std::string(what).append(": colour components must be in [0, 1]"));
    }
    for (int i = 0; i < n_nodes; ++i) {
      const GltfSceneNode& n = s_.nodes[size_t(i)];
      const std::string what = std::string("node ").append(std::to_string(i)).append(" '").append(n.name).append("'");
      if (n.parent < -1 || n.parent >= i) fail(std::string(what).append(": parent ").append(std::to_string(n.parent)).append(" is not an earlier node"));
      if (n.mesh < -1 || n.mesh >= n_meshes) fail(std::string(what).append(": mesh ").append(std::to_string(n.mesh)).append(" out of range"));
      if (!n.translation.allFinite()) fail(std::string(what).append(": translation is not finite"));
      if (!unit_quaternion(n.rotation)) fail(std::string(what).append(": rotation is not a unit quaternion"));
      if (!n.scale.allFinite() || (n.scale.array() == 0.0).any()) fail(std::string(what).append(": scale must be finite and non-zero"));
    }
    for (size_t a = 0; a < s_.animations.size(); ++a) {
      const GltfAnimation& an = s_.animations[a];
      const std::string what = std::string("animation '").append(an.name).append("'");
      if (an.times_s.size() < 2) fail(std::string(what).append(" needs at least 2 key times"));
      for (size_t k = 0; k < an.times_s.size(); ++k)
        if (!std::isfinite(an.times_s[k]) || an.times_s[k] < 0 || (k > 0 && !(an.times_s[k] > an.times_s[k - 1])))
          fail(std::string(what).append(": key times must be finite, >= 0 and strictly increasing"));
      std::vector<bool> seen(s_.nodes.size(), false);
      for (const GltfNodeKeyframes& c : an.channels) {
        if (c.node < 0 || c.node >= n_nodes) fail(std::string(what).append(": node ").append(std::to_string(c.node)).append(" out of range"));
        if (seen[size_t(c.node)]) fail(std::string(what).append(": node ").append(std::to_string(c.node)).append(" is animated twice"));
        seen[size_t(c.node)] = true;
        const std::string cw = std::string(what).append(", node ").append(std::to_string(c.node));
        if (!c.translations.empty() && c.translations.size() != an.times_s.size())
          fail(std::string(cw).append(": ").append(std::to_string(c.translations.size())).append(" translations for ").append(
              std::to_string(an.times_s.size())).append(" key times"));
        if (!c.rotations.empty() && c.rotations.size() != an.times_s.size())
          fail(std::string(cw).append(": ").append(std::to_string(c.rotations.size())).append(" rotations for ").append(
              std::to_string(an.times_s.size())).append(" key times"));
        for (const auto& t : c.translations)
          if (!t.allFinite()) fail(std::string(cw).append(": a translation is not finite"));
        for (const auto& q : c.rotations)
          if (!unit_quaternion(q)) fail(std::string(cw).append(": a rotation is not a unit quaternion"));
      }
    }
  }

  int add_view(size_t offset, size_t length, int target) {
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = offset;
    view.byteLength = length;
    view.target = target;
    model_.bufferViews.push_back(std::move(view));
    return static_cast<int>(model_.bufferViews.size() - 1);
  }

  int add_accessor(int view, int component, size_t count, int type) {
    tinygltf::Accessor acc;
    acc.bufferView = view;
    acc.byteOffset = 0;
    acc.componentType = component;
    acc.count = count;
    acc.type = type;
    model_.accessors.push_back(std::move(acc));
    return static_cast<int>(model_.accessors.size() - 1);
  }

  void add_mesh(const GltfSceneMesh& m) {
    const Mesh& mesh = *m.mesh;
    const size_t nv = mesh.positions_mm.size();
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
    Eigen::Vector3f hi = Eigen::Vector3f::Constant(std::numeric_limits<float>::lowest());
    const size_t pos_offset = data_.size();
    for (const Eigen::Vector3f& v : mesh.positions_mm) {
      for (int i = 0; i < 3; ++i) append_f32(data_, v[i]);
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
    tinygltf::Primitive prim;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    const int pos = add_accessor(add_view(pos_offset, nv * 12, TINYGLTF_TARGET_ARRAY_BUFFER), TINYGLTF_COMPONENT_TYPE_FLOAT, nv,
                                 TINYGLTF_TYPE_VEC3);
    model_.accessors[size_t(pos)].minValues = {lo.x(), lo.y(), lo.z()};
    model_.accessors[size_t(pos)].maxValues = {hi.x(), hi.y(), hi.z()};
    prim.attributes["POSITION"] = pos;
    if (!mesh.normals.empty()) {
      const size_t off = data_.size();
      for (const Eigen::Vector3f& n : mesh.normals)
        for (int i = 0; i < 3; ++i) append_f32(data_, n[i]);
      prim.attributes["NORMAL"] =
          add_accessor(add_view(off, nv * 12, TINYGLTF_TARGET_ARRAY_BUFFER), TINYGLTF_COMPONENT_TYPE_FLOAT, nv, TINYGLTF_TYPE_VEC3);
    }
    const size_t idx_offset = data_.size();
    for (const auto& t : mesh.triangles)
      for (uint32_t i : t) append_u32(data_, i);
    prim.indices = add_accessor(add_view(idx_offset, mesh.triangles.size() * 12, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER),
                                TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, mesh.triangles.size() * 3, TINYGLTF_TYPE_SCALAR);

    tinygltf::Material mat;
    mat.name = m.name;
    mat.pbrMetallicRoughness.baseColorFactor = {m.rgba[0], m.rgba[1], m.rgba[2], m.rgba[3]};
    mat.pbrMetallicRoughness.metallicFactor = 0.0;
    mat.pbrMetallicRoughness.roughnessFactor = 0.7;
    if (m.rgba[3] < 1.0f) mat.alphaMode = "BLEND";
    model_.materials.push_back(std::move(mat));
    prim.material = static_cast<int>(model_.materials.size() - 1);

    tinygltf::Mesh gm;
    gm.name = m.name;
    gm.primitives.push_back(std::move(prim));
    model_.meshes.push_back(std::move(gm));
  }

  static std::vector<double> quat_xyzw(const Eigen::Quaterniond& q) {
    const Eigen::Quaterniond u = q.normalized();
    return {u.x(), u.y(), u.z(), u.w()};
  }

  void add_nodes() {
    tinygltf::Scene scene;
    for (size_t i = 0; i < s_.nodes.size(); ++i) {
      const GltfSceneNode& n = s_.nodes[i];
      tinygltf::Node gn;
      gn.name = n.name;
      gn.mesh = n.mesh;
      if (!n.translation.isZero(0.0)) gn.translation = {n.translation.x(), n.translation.y(), n.translation.z()};
      if (n.rotation.coeffs() != Eigen::Quaterniond::Identity().coeffs()) gn.rotation = quat_xyzw(n.rotation);
      if (n.scale != Eigen::Vector3d::Ones()) gn.scale = {n.scale.x(), n.scale.y(), n.scale.z()};
      model_.nodes.push_back(std::move(gn));
      if (n.parent < 0) scene.nodes.push_back(static_cast<int>(i));
      else model_.nodes[size_t(n.parent)].children.push_back(static_cast<int>(i));
    }
    model_.scenes.push_back(std::move(scene));
    model_.defaultScene = 0;
  }

  void add_animation(const GltfAnimation& a) {
    tinygltf::Animation ga;
    ga.name = a.name;
    const size_t nk = a.times_s.size();
    const size_t t_offset = data_.size();
    for (double t : a.times_s) append_f32(data_, t);
    const int input = add_accessor(add_view(t_offset, nk * 4, 0), TINYGLTF_COMPONENT_TYPE_FLOAT, nk, TINYGLTF_TYPE_SCALAR);
    // glTF requires min and max on a sampler's input; they are the float values written.
    model_.accessors[size_t(input)].minValues = {double(static_cast<float>(a.times_s.front()))};
    model_.accessors[size_t(input)].maxValues = {double(static_cast<float>(a.times_s.back()))};
    auto add_channel = [&](int node, const char* path, int output) {
      tinygltf::AnimationSampler sampler;
      sampler.input = input;
      sampler.output = output;
      sampler.interpolation = "LINEAR";
      ga.samplers.push_back(std::move(sampler));
      tinygltf::AnimationChannel ch;
      ch.sampler = static_cast<int>(ga.samplers.size() - 1);
      ch.target_node = node;
      ch.target_path = path;
      ga.channels.push_back(std::move(ch));
    };
    for (const GltfNodeKeyframes& c : a.channels) {
      if (!c.translations.empty()) {
        const size_t off = data_.size();
        for (const auto& t : c.translations)
          for (int i = 0; i < 3; ++i) append_f32(data_, t[i]);
        add_channel(c.node, "translation",
                    add_accessor(add_view(off, nk * 12, 0), TINYGLTF_COMPONENT_TYPE_FLOAT, nk, TINYGLTF_TYPE_VEC3));
      }
      if (!c.rotations.empty()) {
        const size_t off = data_.size();
        for (const auto& q : c.rotations)
          for (double v : quat_xyzw(q)) append_f32(data_, v);
        add_channel(c.node, "rotation", add_accessor(add_view(off, nk * 16, 0), TINYGLTF_COMPONENT_TYPE_FLOAT, nk, TINYGLTF_TYPE_VEC4));
      }
    }
    model_.animations.push_back(std::move(ga));
  }

  const GltfScene& s_;
  const std::string& path_;
  tinygltf::Model model_;
  std::string data_;
};

}  // namespace

Eigen::Matrix4d gltf_node_matrix(const GltfSceneNode& node) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = node.rotation.normalized().toRotationMatrix() * node.scale.asDiagonal();
  m.topRightCorner<3, 1>() = node.translation;
  return m;
}

void write_gltf_scene(const GltfScene& scene, const std::string& path) {
  tinygltf::Model model = Builder(scene, path).build();
  std::ostringstream glb(std::ios::binary);
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&model, glb, false, true)) throw IoError(path, "glTF serialisation failed");
  write_file_atomic(path, glb.view());
}

}  // namespace og
