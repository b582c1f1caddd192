// The 3D view: renders the scene into its target, shows it, and turns mouse/touch input into
// camera moves and picks.
#include <imgui.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "session.h"
#include "ui_widgets.h"
#include "ui_theme.h"

namespace og::app {
namespace {

// Orientation triad in the lower-left corner: where patient Left, Posterior and Superior point.
void draw_triad(ImDrawList* dl, const Camera& cam, ImVec2 origin, float len) {
  const struct {
    Eigen::Vector3f axis;
    const char* label;
    ImU32 color;
  } axes[] = {{{1, 0, 0}, "L", IM_COL32(235, 90, 80, 255)},
              {{0, 1, 0}, "P", IM_COL32(110, 210, 110, 255)},
              {{0, 0, 1}, "S", IM_COL32(100, 160, 255, 255)}};
  for (const auto& a : axes) {
    const float x = a.axis.dot(cam.right()), y = a.axis.dot(cam.up());
    const ImVec2 end(origin.x + x * len, origin.y - y * len);
    dl->AddLine(origin, end, a.color, 3.0f);
    dl->AddText(ImVec2(end.x + 3, end.y - 10), a.color, a.label);
  }
}

// The picks of the plane and curve tools: small spheres, the curve as an on-top polyline.
void add_tool_points(gfx::Scene3D& scene, const PlanState& plan) {
  for (const auto& q : plan.plane_points) scene.spheres.push_back({q, 1.2f, Eigen::Vector4f(1.0f, 0.55f, 0.15f, 1.0f)});
  for (const auto& q : plan.curve_points) scene.spheres.push_back({q, 1.0f, Eigen::Vector4f(0.95f, 0.9f, 0.2f, 1.0f)});
  if (plan.curve_points.size() >= 2) {
    gfx::DrawPolyline line;
    line.points_mm = plan.curve_points;
    line.color = Eigen::Vector4f(0.95f, 0.9f, 0.2f, 1.0f);
    line.width_px = 3.0f;
    line.closed = plan.curve_closed;
    line.on_top = true;
    scene.polylines.push_back(std::move(line));
  }
}

// A previewed template's cuts (not yet in the plan): each plane's bound and each curve's swept
// outline, orange, over the bone, with its name.
void add_template_preview(gfx::Scene3D& scene, const PlanState& plan, float ui_scale) {
  const Eigen::Vector4f orange(1.0f, 0.62f, 0.15f, 1.0f);
  for (const plan::Op& op : plan.template_cuts) {
    gfx::DrawPolyline line;
    line.color = orange;
    line.width_px = 3.0f * ui_scale;
    line.on_top = true;
    if (const auto* c = std::get_if<plan::OpCutPlane>(&op)) {
      line.closed = true;
      if (!c->polygon_mm.empty()) {
        for (const auto& q : c->polygon_mm) line.points_mm.push_back(q.cast<float>());
      } else {
        // A disc bound: its rim.
        Eigen::Vector3d u = c->normal.unitOrthogonal(), v = c->normal.normalized().cross(u);
        for (int k = 0; k < 48; ++k) {
          const double t = 2 * 3.14159265358979 * k / 48;
          line.points_mm.push_back((c->point_mm + c->radius_mm * (std::cos(t) * u + std::sin(t) * v)).cast<float>());
        }
      }
      // Named at its first corner (the planes of a template share a centre line).
      scene.labels.push_back({(c->polygon_mm.empty() ? c->point_mm : c->polygon_mm.front()).cast<float>(), c->name});
    } else if (const auto* k = std::get_if<plan::OpCutCurve>(&op)) {
      // The curve and its end after the sweep, joined at both ends: the swept surface's outline.
      const Eigen::Vector3d sweep = k->direction.normalized() * k->depth_mm;
      for (const auto& q : k->points_mm) line.points_mm.push_back(q.cast<float>());
      for (auto it = k->points_mm.rbegin(); it != k->points_mm.rend(); ++it) line.points_mm.push_back((*it + sweep).cast<float>());
      line.closed = true;
      if (!k->points_mm.empty()) scene.labels.push_back({k->points_mm.front().cast<float>(), k->name});
    }
    if (!line.points_mm.empty()) scene.polylines.push_back(std::move(line));
  }
}

}  // namespace

void Session::draw_view3d(float x, float y, float w, float h) {
  ImGui::SetNextWindowPos(ImVec2(x, y));
  ImGui::SetNextWindowSize(ImVec2(w, h));
  ImGui::PushStyleVar(ImGuiStyleVar_WindowPadding, ImVec2(0, 0));
  if (ImGui::Begin("##view3d", nullptr, kFixedView)) {
    const ImVec2 p0 = ImGui::GetCursorScreenPos();
    const ImVec2 size = ImGui::GetContentRegionAvail();
    const ImGuiIO& io = ImGui::GetIO();
    const int tw = std::max(1, int(size.x * io.DisplayFramebufferScale.x)), th = std::max(1, int(size.y * io.DisplayFramebufferScale.y));
    view3d_.resize(tw, th);
    Camera& cam = state_.view.camera;

    // While the camera is being moved, draw the lighter copy of the surface (when there is one).
    const bool moving = ImGui::IsMouseDown(ImGuiMouseButton_Left) || ImGui::IsMouseDown(ImGuiMouseButton_Right) ||
                        ImGui::IsMouseDown(ImGuiMouseButton_Middle) || io.MouseWheel != 0.0f;
    const gfx::MeshId bone_mesh = (moving && bone_lod_gpu_ >= 0) ? bone_lod_gpu_ : bone_gpu_;

    // Scene: the bone (or, once the plan has split it, its segments), landmarks, the cut being
    // previewed, the cursor and its label.
    gfx::Scene3D scene;
    const PlanState& plan = plan_.state();
    const bool show_segments = plan.result && !segment_gpu_.empty() &&
                               std::any_of(segment_gpu_.begin(), segment_gpu_.end(), [](gfx::MeshId id) { return id >= 0; });
    // Navigate mode: the tracked segment planned and current, the points of interest (ui_nav.cpp).
    const bool navigate = state_.mode == Mode::Navigate;
    const bool nav_segments = navigate && show_segments && nav_.state().guidance.plan() && nav_.state().plan_from == "the current plan";
    if (navigate) add_nav_scene(scene);
    if (nav_segments) {
      // add_nav_scene drew the plan's segments, tracked and planned: neither they nor the bone here.
    } else if (show_segments) {
      for (size_t i = 0; i < segment_gpu_.size(); ++i) {
        if (segment_gpu_[i] < 0 || !plan.segment_visible[i]) continue;
        const Eigen::Vector3f& c = plan.result->segments[i].color;
        scene.meshes.push_back({segment_gpu_[i], plan.result->segments[i].T_plan_init.matrix().cast<float>(),
                                Eigen::Vector4f(c.x(), c.y(), c.z(), plan.segment_opacity[i] * state_.view.bone_opacity)});
      }
      // Where segments interfere in their planned positions: red lines on both surfaces (Figure 17).
      if (plan.show_collision_lines) {
        for (const auto& col : plan.result->collisions) {
          const plan::CaseSegment* a = plan.result->find_segment(col.a);
          if (!a || col.result.segments.empty()) continue;
          gfx::DrawPolyline line;
          line.segments = true;
          line.color = Eigen::Vector4f(1.0f, 0.12f, 0.10f, 1.0f);
          line.width_px = 2.5f * state_.ui.scale;
          line.points_mm.reserve(2 * col.result.segments.size());
          for (const auto& sg : col.result.segments) {
            line.points_mm.push_back((a->T_plan_init * sg.p0_mm).cast<float>());
            line.points_mm.push_back((a->T_plan_init * sg.p1_mm).cast<float>());
          }
          scene.polylines.push_back(std::move(line));
        }
      }
    } else if (bone_mesh >= 0) {
      gfx::DrawMesh m;
      m.mesh = bone_mesh;
      m.color.w() = state_.view.bone_opacity;
      scene.meshes.push_back(m);
    }
    if (plan.result && !navigate) {
      for (const auto& l : plan.result->landmarks.list()) {
        const Eigen::Vector3f p = l.p_ct_mm.cast<float>();
        scene.spheres.push_back({p, 1.8f, Eigen::Vector4f(0.25f, 0.85f, 1.0f, 1.0f)});
        scene.labels.push_back({p, l.name});
      }
    }
    if (plan.preview_cut) {
      const Eigen::Vector3f n = Eigen::Vector3f(plan.cut_normal.data());
      if (n.norm() > 1e-6f)
        scene.planes.push_back({Eigen::Vector3f(plan.cut_point_mm.data()), n.normalized(), plan.cut_radius_mm,
                                Eigen::Vector4f(1.0f, 0.35f, 0.25f, 0.30f)});
    }
    add_tool_points(scene, plan);
    add_template_preview(scene, plan, state_.ui.scale);
    if (state_.view.last_pick) {
      const PickHit& hit = *state_.view.last_pick;
      scene.spheres.push_back({hit.point_mm, 1.6f, Eigen::Vector4f(1.0f, 0.25f, 0.2f, 1.0f)});
      char buf[96];
      std::snprintf(buf, sizeof buf, "%.1f, %.1f, %.1f mm", hit.point_mm.x(), hit.point_mm.y(), hit.point_mm.z());
      scene.labels.push_back({hit.point_mm, buf});
    }
    // Drawn again only when what it shows differs from the last picture (the scene's value itself).
    if (!view3d_drawn_ || view3d_drawn_->width_px != tw || view3d_drawn_->height_px != th || !(view3d_drawn_->camera == cam) ||
        !(view3d_drawn_->scene == scene)) {
      view3d_labels_ = renderer_.render_3d(view3d_, scene, cam);
      ++render_counts_.view3d;
      view3d_drawn_ = View3dDrawn{std::move(scene), cam, tw, th};
    }
    const auto& labels = view3d_labels_;

    // The image: OpenGL's rows run bottom-up.
    ImGui::InvisibleButton("##canvas", size, ImGuiButtonFlags_MouseButtonLeft | ImGuiButtonFlags_MouseButtonRight |
                                                 ImGuiButtonFlags_MouseButtonMiddle);
    const bool hovered = ImGui::IsItemHovered(), active = ImGui::IsItemActive();
    ImDrawList* dl = ImGui::GetWindowDrawList();
    dl->AddImage(reinterpret_cast<ImTextureID>(static_cast<intptr_t>(view3d_.texture())), p0,
                 ImVec2(p0.x + size.x, p0.y + size.y), ImVec2(0, 1), ImVec2(1, 0));

    // Input: left drag orbits (one finger on a touchscreen), right/middle drag pans, wheel zooms,
    // a left click without a drag picks.
    if (active && ImGui::IsMouseDragging(ImGuiMouseButton_Left, 2.0f)) cam.orbit(io.MouseDelta.x, io.MouseDelta.y);
    if (active && (ImGui::IsMouseDragging(ImGuiMouseButton_Right, 2.0f) || ImGui::IsMouseDragging(ImGuiMouseButton_Middle, 2.0f)))
      cam.pan(io.MouseDelta.x, io.MouseDelta.y, size.y);
    if (hovered && io.MouseWheel != 0.0f)  // towards the point under the cursor
      cam.zoom_at(std::pow(0.88f, io.MouseWheel), io.MousePos.x - p0.x, io.MousePos.y - p0.y, size.x, size.y);
    if (hovered && ImGui::IsMouseReleased(ImGuiMouseButton_Left) && io.MouseDragMaxDistanceSqr[0] < 16.0f && bone_pick_ >= 0) {
      const Ray ray = cam.screen_ray(io.MousePos.x - p0.x, io.MousePos.y - p0.y, size.x, size.y);
      // Picks land on the segments (where they are planned to be) when there are any; hidden ones
      // let the ray through.
      for (size_t i = 0; i < segment_pick_.size() && i < plan.segment_visible.size(); ++i)
        if (segment_pick_[i] >= 0) picker_.set_visible(segment_pick_[i], plan.segment_visible[i]);
      if (auto hit = picker_.pick(ray)) {
        state_.view.last_pick = hit;
        // Tools and slices work on the CT as scanned: a point on a moved segment goes back to
        // where that bone is in the CT.
        Eigen::Vector3f p_ct = hit->point_mm;
        for (size_t i = 0; i < segment_pick_.size(); ++i)
          if (segment_pick_[i] == hit->object && plan.result)
            p_ct = (plan.result->segments[i].T_plan_init.inverse() * hit->point_mm.cast<double>()).cast<float>();
        set_cursor(p_ct);
        plan_apply(plan_action::Click{p_ct, true});
      }
    }

    // Labels, orientation triad, on-screen zoom and pan buttons (touch).
    ui::LabelPlacer placer(ImVec2(p0.x + 4, p0.y + 2), ImVec2(p0.x + size.x - 4, p0.y + size.y - 2));
    for (const auto& l : labels) {
      if (!l.in_front) continue;
      const ImVec2 ts = ImGui::CalcTextSize(l.text.c_str());
      const ImVec2 point(p0.x + l.position_px.x() / io.DisplayFramebufferScale.x, p0.y + l.position_px.y() / io.DisplayFramebufferScale.y);
      const ImVec2 asked(point.x + 10, point.y - 12);
      const ImVec2 at = placer.place(asked, ImVec2(ts.x + 8, ts.y + 4));
      if (ui::LabelPlacer::moved(asked, at)) dl->AddLine(point, ImVec2(at.x - 4, at.y + 0.5f * ts.y), IM_COL32(255, 255, 255, 200), 1.5f);
      dl->AddRectFilled(ImVec2(at.x - 4, at.y - 2), ImVec2(at.x + ts.x + 4, at.y + ts.y + 2), IM_COL32(0, 0, 0, 170), 4.0f);
      dl->AddText(at, IM_COL32(255, 255, 255, 255), l.text.c_str());
    }
    const float s = state_.ui.scale;
    // Navigate mode: the banner and the guidance numbers; the view's buttons go below the banner.
    const float below_banner = navigate ? draw_nav_banner(p0.x, p0.y, size.x) - p0.y : 0.0f;
    draw_triad(dl, cam, ImVec2(p0.x + 50 * s, p0.y + size.y - 50 * s), 34 * s);
    const float b = 56 * s, pad = 10 * s;
    struct Btn {
      const char* label;
      float col, row;
      int action;
    } buttons[] = {{"+", 1, 0, 0}, {"-", 1, 1, 1}, {"^", 1, 2.5f, 2}, {"<", 0, 3.5f, 3}, {">", 2, 3.5f, 4}, {"v", 1, 4.5f, 5}};
    for (const Btn& bt : buttons) {
      ImGui::SetCursorScreenPos(ImVec2(p0.x + size.x - pad - (3 - bt.col) * b, p0.y + below_banner + pad + bt.row * b));
      ImGui::PushID(bt.action);
      ImGui::PushStyleColor(ImGuiCol_Button, ImVec4(0.20f, 0.25f, 0.32f, 0.75f));
      if (ImGui::Button(bt.label, ImVec2(b - 4 * s, b - 4 * s))) {
        const float step = 0.08f * size.y;
        switch (bt.action) {
          case 0: cam.zoom(0.8f); break;
          case 1: cam.zoom(1.25f); break;
          case 2: cam.pan(0, -step, size.y); break;
          case 3: cam.pan(-step, 0, size.y); break;
          case 4: cam.pan(step, 0, size.y); break;
          case 5: cam.pan(0, step, size.y); break;
        }
      }
      ImGui::PopStyleColor();
      ImGui::PopID();
    }
    if (!state_.case_data.bone && !state_.job.running()) {
      const char* msg = state_.case_data.error.empty() ? "No surface" : "Could not open the case (see the status bar)";
      const ImVec2 ts = ImGui::CalcTextSize(msg);
      dl->AddText(ImVec2(p0.x + (size.x - ts.x) * 0.5f, p0.y + (size.y - ts.y) * 0.5f), IM_COL32(220, 220, 220, 255), msg);
    }
  }
  ImGui::End();
  ImGui::PopStyleVar();
}

}  // namespace og::app
