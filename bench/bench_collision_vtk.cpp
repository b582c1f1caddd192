// vtkCollisionDetectionFilter for bench_collision.cpp (C++17: see bench_collision_vtk.h).
#include "bench_collision_vtk.h"

#include <vtkCellArray.h>
#include <vtkCollisionDetectionFilter.h>
#include <vtkFloatArray.h>
#include <vtkIdTypeArray.h>
#include <vtkMatrix4x4.h>
#include <vtkNew.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>

#include <algorithm>
#include <chrono>

namespace og::bench {
namespace {

vtkNew<vtkPolyData> to_vtk(const PlainMesh& m) {
  vtkNew<vtkFloatArray> xyz;
  xyz->SetNumberOfComponents(3);
  xyz->SetNumberOfTuples(vtkIdType(m.vertex_count));
  std::copy(m.positions_mm, m.positions_mm + 3 * m.vertex_count, xyz->GetPointer(0));
  vtkNew<vtkPoints> points;
  points->SetData(xyz);
  vtkNew<vtkCellArray> cells;
  cells->AllocateExact(vtkIdType(m.triangle_count), vtkIdType(3 * m.triangle_count));
  for (size_t t = 0; t < m.triangle_count; ++t) {
    const vtkIdType ids[3] = {m.triangles[3 * t], m.triangles[3 * t + 1], m.triangles[3 * t + 2]};
    cells->InsertNextCell(3, ids);
  }
  vtkNew<vtkPolyData> poly;
  poly->SetPoints(points);
  poly->SetPolys(cells);
  return poly;
}

}  // namespace

VtkCollision vtk_collide(const PlainMesh& a, const PlainMesh& b, const double T_a_b[16]) {
  vtkNew<vtkPolyData> pa = to_vtk(a), pb = to_vtk(b);
  vtkNew<vtkMatrix4x4> identity, m_ab;
  m_ab->DeepCopy(T_a_b);
  const auto t0 = std::chrono::steady_clock::now();
  vtkNew<vtkCollisionDetectionFilter> filter;
  filter->SetInputData(0, pa);
  filter->SetInputData(1, pb);
  filter->SetMatrix(0, identity);
  filter->SetMatrix(1, m_ab);
  filter->SetCollisionModeToAllContacts();
  filter->GenerateScalarsOff();
  filter->Update();
  VtkCollision out;
  out.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const int n = filter->GetNumberOfContacts();
  out.contacts = n > 0 ? size_t(n) : 0;
  vtkIdTypeArray* ca = filter->GetContactCells(0);
  vtkIdTypeArray* cb = filter->GetContactCells(1);
  if (ca && cb) {
    const vtkIdType k = std::min(ca->GetNumberOfTuples(), cb->GetNumberOfTuples());
    for (vtkIdType i = 0; i < k; ++i) out.pairs.emplace_back(uint32_t(ca->GetValue(i)), uint32_t(cb->GetValue(i)));
  }
  std::sort(out.pairs.begin(), out.pairs.end());
  out.pairs.erase(std::unique(out.pairs.begin(), out.pairs.end()), out.pairs.end());
  return out;
}

}  // namespace og::bench
