// glTF 2.0 binary (.glb) files: one mesh written (mm, scaled to metres by its node); read with node transforms.
// Readers load the whole file first and check every count against the bytes there; writers build
// the file in memory and write it atomically (engine/file_io.h).
#include "engine/mesh_io.h"

#include "mesh_io_internal.h"

// tinygltf (and the nlohmann/json it includes) is third-party code: keep its warnings out of ours.
// Images are never read or written, so stb is left out; the test binary includes tiny_gltf.h with
// the same two macros and links against the implementation compiled here.
#define TINYGLTF_IMPLEMENTATION
#include "tinygltf_include.h"

namespace og {
using namespace mesh_io;

// ================================================================================================
// glTF binary

void write_glb(const Mesh& mesh, const std::string& path, const std::string& name) {
  check_mesh_for_writing(mesh, path);
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "OrthoGuide";
  {
    tinygltf::Value::Object extras;
    extras["units"] = tinygltf::Value(std::string("mm"));
    extras["note"] = tinygltf::Value(std::string(
        "positions are in millimetres; the node scale of 0.001 converts them to the metres of glTF"));
    model.asset.extras = tinygltf::Value(std::move(extras));
  }

  tinygltf::Node node;
  node.name = name;
  node.scale = {0.001, 0.001, 0.001};

  if (!mesh.triangles.empty()) {
    const size_t nv = mesh.positions_mm.size();
    const bool normals = !mesh.normals.empty();
    tinygltf::Buffer buffer;
    std::string data;
    data.reserve(nv * (normals ? 24 : 12) + mesh.triangles.size() * 12);
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
    Eigen::Vector3f hi = Eigen::Vector3f::Constant(std::numeric_limits<float>::lowest());
    for (const Eigen::Vector3f& v : mesh.positions_mm) {
      for (int i = 0; i < 3; ++i) append_le(data, v[i]);
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
    const size_t normals_offset = data.size();
    if (normals)
      for (const Eigen::Vector3f& n : mesh.normals)
        for (int i = 0; i < 3; ++i) append_le(data, n[i]);
    const size_t indices_offset = data.size();
    for (const auto& t : mesh.triangles)
      for (uint32_t i : t) append_le(data, i);
    buffer.data.assign(data.begin(), data.end());
    model.buffers.push_back(std::move(buffer));

    auto add_view = [&](size_t offset, size_t length, int target) {
      tinygltf::BufferView view;
      view.buffer = 0;
      view.byteOffset = offset;
      view.byteLength = length;
      view.target = target;
      model.bufferViews.push_back(std::move(view));
      return int(model.bufferViews.size() - 1);
    };
    auto add_accessor = [&](int view, int component, size_t count, int type) {
      tinygltf::Accessor acc;
      acc.bufferView = view;
      acc.byteOffset = 0;
      acc.componentType = component;
      acc.count = count;
      acc.type = type;
      model.accessors.push_back(std::move(acc));
      return int(model.accessors.size() - 1);
    };

    tinygltf::Primitive prim;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    const int pos_acc = add_accessor(add_view(0, nv * 12, TINYGLTF_TARGET_ARRAY_BUFFER),
                                     TINYGLTF_COMPONENT_TYPE_FLOAT, nv, TINYGLTF_TYPE_VEC3);
    model.accessors[size_t(pos_acc)].minValues = {lo.x(), lo.y(), lo.z()};
    model.accessors[size_t(pos_acc)].maxValues = {hi.x(), hi.y(), hi.z()};
    prim.attributes["POSITION"] = pos_acc;
    if (normals)
      prim.attributes["NORMAL"] = add_accessor(add_view(normals_offset, nv * 12, TINYGLTF_TARGET_ARRAY_BUFFER),
                                               TINYGLTF_COMPONENT_TYPE_FLOAT, nv, TINYGLTF_TYPE_VEC3);
    prim.indices = add_accessor(
        add_view(indices_offset, mesh.triangles.size() * 12, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER),
        TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, mesh.triangles.size() * 3, TINYGLTF_TYPE_SCALAR);

    tinygltf::Mesh gmesh;
    gmesh.name = name;
    gmesh.primitives.push_back(std::move(prim));
    model.meshes.push_back(std::move(gmesh));
    node.mesh = 0;
  }
  model.nodes.push_back(std::move(node));
  tinygltf::Scene scene;
  scene.nodes.push_back(0);
  model.scenes.push_back(std::move(scene));
  model.defaultScene = 0;

  std::ostringstream glb(std::ios::binary);
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&model, glb, false, true))
    throw IoError(path, "glTF serialisation failed");
  write_file_atomic(path, glb.view());
}

// ================================================================================================
// Dispatch

namespace {

bool ignore_image(tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) {
  return true;  // textures are not read: only the geometry matters here
}

// The bytes an accessor covers, element by element: (base pointer, stride, count).
struct AccessorView {
  const unsigned char* data = nullptr;
  size_t stride = 0, count = 0;
  int component = 0, type = 0;
};

AccessorView view_of(const tinygltf::Model& m, int index, const std::string& path) {
  if (index < 0 || size_t(index) >= m.accessors.size()) throw IoError(path, "accessor index out of range");
  const tinygltf::Accessor& a = m.accessors[size_t(index)];
  if (a.bufferView < 0 || size_t(a.bufferView) >= m.bufferViews.size()) throw IoError(path, "accessor without a buffer view");
  const tinygltf::BufferView& v = m.bufferViews[size_t(a.bufferView)];
  if (v.buffer < 0 || size_t(v.buffer) >= m.buffers.size()) throw IoError(path, "buffer index out of range");
  const tinygltf::Buffer& b = m.buffers[size_t(v.buffer)];
  const int ncomp = tinygltf::GetNumComponentsInType(static_cast<uint32_t>(a.type));
  const int csize = tinygltf::GetComponentSizeInBytes(static_cast<uint32_t>(a.componentType));
  if (ncomp <= 0 || csize <= 0) throw IoError(path, "accessor of an unknown type");
  const size_t elem = size_t(ncomp) * size_t(csize);
  const size_t stride = v.byteStride ? v.byteStride : elem;
  const size_t start = v.byteOffset + a.byteOffset;
  if (a.count > 0 && (start + stride * (a.count - 1) + elem > b.data.size() || a.byteOffset + stride * (a.count - 1) + elem > v.byteLength))
    throw IoError(path, "accessor runs past its buffer");
  return {b.data.data() + start, stride, a.count, a.componentType, a.type};
}

Eigen::Matrix4d node_local(const tinygltf::Node& n) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  if (n.matrix.size() == 16) {
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) M(r, c) = n.matrix[size_t(4 * c + r)];  // column-major
    return M;
  }
  Eigen::Affine3d T = Eigen::Affine3d::Identity();
  if (n.translation.size() == 3) T.translate(Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]));
  if (n.rotation.size() == 4) T.rotate(Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]).normalized());
  if (n.scale.size() == 3) T.scale(Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]));
  return T.matrix();
}

void append_node(const tinygltf::Model& m, int index, const Eigen::Matrix4d& parent, Mesh& out, bool& all_normals,
                 const std::string& path, int depth) {
  if (index < 0 || size_t(index) >= m.nodes.size() || depth > 64) throw IoError(path, "bad node tree");
  const tinygltf::Node& node = m.nodes[size_t(index)];
  const Eigen::Matrix4d W = parent * node_local(node);
  if (node.mesh >= 0) {
    if (size_t(node.mesh) >= m.meshes.size()) throw IoError(path, "mesh index out of range");
    const Eigen::Matrix3d N = W.topLeftCorner<3, 3>().inverse().transpose();
    for (const tinygltf::Primitive& prim : m.meshes[size_t(node.mesh)].primitives) {
      if (prim.mode != -1 && prim.mode != TINYGLTF_MODE_TRIANGLES) continue;
      const auto pos_it = prim.attributes.find("POSITION");
      if (pos_it == prim.attributes.end()) continue;
      const AccessorView pv = view_of(m, pos_it->second, path);
      if (pv.component != TINYGLTF_COMPONENT_TYPE_FLOAT || pv.type != TINYGLTF_TYPE_VEC3) throw IoError(path, "POSITION is not float VEC3");
      const auto nrm_it = prim.attributes.find("NORMAL");
      std::optional<AccessorView> nv;
      if (nrm_it != prim.attributes.end()) {
        nv = view_of(m, nrm_it->second, path);
        if (nv->component != TINYGLTF_COMPONENT_TYPE_FLOAT || nv->type != TINYGLTF_TYPE_VEC3 || nv->count != pv.count) nv.reset();
      }
      if (!nv) all_normals = false;
      const size_t base = out.positions_mm.size();
      for (size_t i = 0; i < pv.count; ++i) {
        float p[3];
        std::memcpy(p, pv.data + i * pv.stride, sizeof p);
        const Eigen::Vector4d q = W * Eigen::Vector4d(p[0], p[1], p[2], 1.0);
        out.positions_mm.push_back((q.head<3>() * 1000.0).cast<float>());
        if (nv) {
          float nn[3];
          std::memcpy(nn, nv->data + i * nv->stride, sizeof nn);
          const Eigen::Vector3d n3 = N * Eigen::Vector3d(nn[0], nn[1], nn[2]);
          out.normals.push_back(n3.norm() > 0 ? Eigen::Vector3f(n3.normalized().cast<float>()) : Eigen::Vector3f::Zero());
        }
      }
      std::vector<uint32_t> idx;
      if (prim.indices >= 0) {
        const AccessorView iv = view_of(m, prim.indices, path);
        if (iv.type != TINYGLTF_TYPE_SCALAR) throw IoError(path, "indices are not scalars");
        idx.resize(iv.count);
        for (size_t i = 0; i < iv.count; ++i) {
          const unsigned char* e = iv.data + i * iv.stride;
          if (iv.component == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) idx[i] = *e;
          else if (iv.component == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) {
            uint16_t v;
            std::memcpy(&v, e, sizeof v);
            idx[i] = v;
          } else if (iv.component == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) std::memcpy(&idx[i], e, sizeof(uint32_t));
          else throw IoError(path, "indices of an unsupported component type");
          if (idx[i] >= pv.count) throw IoError(path, "index out of range");
        }
      } else {
        idx.resize(pv.count);
        for (size_t i = 0; i < pv.count; ++i) idx[i] = uint32_t(i);
      }
      if (idx.size() % 3 != 0) throw IoError(path, "triangle indices not a multiple of 3");
      const bool flip = W.topLeftCorner<3, 3>().determinant() < 0;
      for (size_t t = 0; t + 2 < idx.size(); t += 3) {
        const uint32_t a = uint32_t(base) + idx[t], b = uint32_t(base) + idx[t + 1], c = uint32_t(base) + idx[t + 2];
        out.triangles.push_back(flip ? std::array<uint32_t, 3>{a, c, b} : std::array<uint32_t, 3>{a, b, c});
      }
    }
  }
  for (int child : node.children) append_node(m, child, W, out, all_normals, path, depth + 1);
}

}  // namespace

Mesh read_glb(const std::string& path) {
  const std::string bytes = read_whole_file(path);
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(ignore_image, nullptr);
  tinygltf::Model model;
  std::string err, warn;
  if (!loader.LoadBinaryFromMemory(&model, &err, &warn, reinterpret_cast<const unsigned char*>(bytes.data()),
                                   static_cast<unsigned int>(bytes.size())))
    throw IoError(path, err.empty() ? std::string("not a glTF binary") : err);
  std::vector<int> roots;
  if (model.defaultScene >= 0 && size_t(model.defaultScene) < model.scenes.size()) roots = model.scenes[size_t(model.defaultScene)].nodes;
  else if (!model.scenes.empty()) roots = model.scenes.front().nodes;
  else {
    std::vector<bool> child(model.nodes.size(), false);
    for (const auto& n : model.nodes)
      for (int c : n.children)
        if (c >= 0 && size_t(c) < child.size()) child[size_t(c)] = true;
    for (size_t i = 0; i < child.size(); ++i)
      if (!child[i]) roots.push_back(int(i));
  }
  Mesh out;
  bool all_normals = true;
  for (int r : roots) append_node(model, r, Eigen::Matrix4d::Identity(), out, all_normals, path, 0);
  if (!all_normals) out.normals.clear();
  if (out.triangles.empty()) throw IoError(path, "no triangles");
  return out;
}


}  // namespace og
