// Frame time of the 3D view on the sample skull with this machine's OpenGL (llvmpipe when there
// is no GPU), full resolution and simplified (the 20 % copy the window draws while the view
// moves), each uploaded as closed (the padded iso-surface is watertight: back faces culled, as
// the window draws it) and as open (every face drawn); and of a whole UI frame (ImGui included).
//
//   build/bench/og_bench_frame
#include <benchmark/benchmark.h>
#include <epoxy/gl.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <thread>

#include "engine/gl_context.h"
#include "engine/isosurface.h"
#include "engine/mesh_ops.h"
#include "engine/paths.h"
#include "engine/renderer.h"
#include "engine/volume_io.h"
#include "gui.h"
#include "session.h"

namespace {

struct Fixture {
  std::unique_ptr<og::app::HeadlessUi> ui;  // owns the EGL context
  std::unique_ptr<og::gfx::Renderer> renderer;
  og::Mesh full, simplified;
  og::gfx::MeshId full_id = -1, simplified_id = -1, full_open_id = -1, simplified_open_id = -1;
  og::Camera camera;

  Fixture() {
    ui = std::make_unique<og::app::HeadlessUi>();
    const og::Volume v = og::read_inv3(og::sample_case_path());
    og::IsoSurfaceOptions opt;
    opt.iso = og::kIsoBoneHU;
    full = og::extract_isosurface(v, opt);
    simplified = og::simplify(full, 0.2f);
    renderer = std::make_unique<og::gfx::Renderer>();
    full_id = renderer->upload(full, true);
    simplified_id = renderer->upload(simplified, true);
    full_open_id = renderer->upload(full, false);
    simplified_open_id = renderer->upload(simplified, false);
    camera.set_view(og::StandardView::Frontal);
    camera.fit(renderer->bounds(full_id), 1280.0f / 800.0f);
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

void BM_Render3D(benchmark::State& state) {
  Fixture& f = fixture();
  const bool simplified = state.range(0) != 0, closed = state.range(1) != 0;
  og::gfx::RenderTarget target;
  target.resize(1280, 800);
  og::gfx::Scene3D scene;
  og::gfx::DrawMesh m;
  m.mesh = simplified ? (closed ? f.simplified_id : f.simplified_open_id) : (closed ? f.full_id : f.full_open_id);
  scene.meshes.push_back(m);
  for (auto _ : state) {
    f.camera.orbit(2.0f, 0.0f);
    f.renderer->render_3d(target, scene, f.camera);
    glFinish();
  }
  state.counters["triangles"] = double(simplified ? f.simplified.triangle_count() : f.full.triangle_count());
  state.counters["fps"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Render3D)->ArgNames({"simplified", "closed"})->ArgsProduct({{0, 1}, {1, 0}})->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

void BM_UiFrame(benchmark::State& state) {
  Fixture& f = fixture();
  og::app::Session session;
  session.open_case(og::sample_case_path());
  while (session.busy()) {
    f.ui->frame(session, 1600, 1000);
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  const bool orbiting = state.range(0) != 0;
  for (auto _ : state) {
    if (orbiting) session.state().view.camera.orbit(2.0f, 0.0f);  // the 3D view must be redrawn
    f.ui->frame(session, 1600, 1000);
    benchmark::DoNotOptimize(f.ui->capture().rgba.data());
  }
  state.counters["fps"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}
// orbiting:0 is an idle frame (views unchanged, only ImGui redrawn); orbiting:1 redraws the 3D view.
BENCHMARK(BM_UiFrame)->ArgName("orbiting")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

}  // namespace

int main(int argc, char** argv) {
  if (!std::filesystem::exists(og::sample_case_path())) {
    std::fprintf(stderr, "og_bench_frame: sample case missing (run tools/fetch-sample.sh)\n");
    return 1;
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  fixture();
  std::printf("OpenGL renderer: %s\n", reinterpret_cast<const char*>(glGetString(GL_RENDERER)));
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
