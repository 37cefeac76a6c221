#include "cannula/visual/mesh_export.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <set>

#include "cannula/core/bytes.h"
#include "cannula/core/error.h"
#include "cannula/geometry/point_cloud.h"
#include "cannula/geometry/sphere.h"
#include "cannula/geometry/sphere_mesh.h"
#include "cannula/geometry/stl_writer.h"
#include "cannula/visual/cloud_sample.h"

namespace cannula::visual {

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string safeName(const std::string& s) {
  std::string out;
  for (char c : s)
    out += std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' ? c : '_';
  return out.empty() ? "unnamed" : out;
}

void addUnique(std::vector<ExportObject>& objects, std::set<std::string>& used, ExportObject o) {
  std::string name = o.name;
  for (int k = 2; used.count(name); ++k) name = o.name + "_" + std::to_string(k);
  used.insert(name);
  o.name = name;
  objects.push_back(std::move(o));
}

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

std::string point(const Eigen::Vector3d& p) {
  return num(p.x()) + " " + num(p.y()) + " " + num(p.z());
}

std::string encodePly(const std::vector<ExportObject>& objects, const std::string& units) {
  std::size_t nv = 0, nf = 0;
  for (const auto& o : objects) {
    nv += o.mesh.vertices.size();
    nf += o.mesh.triangles.size();
  }
  std::string s =
      "ply\nformat binary_little_endian 1.0\ncomment cannula export, units " + units + "\n";
  std::size_t first = 0;
  for (const auto& o : objects) {
    if (o.mesh.triangles.empty()) continue;
    s += "comment object " + o.name + " faces " + std::to_string(first) + "-" +
         std::to_string(first + o.mesh.triangles.size() - 1) + "\n";
    first += o.mesh.triangles.size();
  }
  s += "element vertex " + std::to_string(nv) +
       "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
       std::to_string(nf) + "\nproperty list uchar int vertex_indices\nend_header\n";
  for (const auto& o : objects)
    for (const auto& p : o.mesh.vertices)
      for (int k = 0; k < 3; ++k) appendF32LE(s, p[k]);
  std::uint32_t offset = 0;
  for (const auto& o : objects) {
    for (const auto& t : o.mesh.triangles) {
      s += static_cast<char>(3);
      for (int k = 0; k < 3; ++k) appendU32LE(s, offset + static_cast<std::uint32_t>(t[k]));
    }
    offset += static_cast<std::uint32_t>(o.mesh.vertices.size());
  }
  return s;
}

std::string encodeStl(const std::vector<ExportObject>& objects, const std::string& units) {
  std::vector<const geometry::TriangleMesh*> parts;
  for (const auto& o : objects) parts.push_back(&o.mesh);
  return geometry::binaryStl(parts, "cannula export, units " + units);
}

std::string encodeObj(const std::vector<ExportObject>& objects, const std::string& units) {
  std::string s = "# cannula export, units " + units + "\n";
  std::size_t base = 1;
  for (const auto& o : objects) {
    s += "o " + o.name + "\n";
    for (const auto& p : o.mesh.vertices) s += "v " + point(p) + "\n";
    for (const auto& p : o.polyline) s += "v " + point(p) + "\n";
    for (const auto& p : o.points) s += "v " + point(p) + "\n";
    for (const auto& t : o.mesh.triangles)
      s += "f " + std::to_string(base + t[0]) + " " + std::to_string(base + t[1]) + " " +
           std::to_string(base + t[2]) + "\n";
    base += o.mesh.vertices.size();
    if (o.polyline.size() >= 2) {
      s += "l";
      for (std::size_t i = 0; i < o.polyline.size(); ++i) s += " " + std::to_string(base + i);
      s += "\n";
    }
    base += o.polyline.size();
    if (!o.points.empty()) {
      s += "p";
      for (std::size_t i = 0; i < o.points.size(); ++i) s += " " + std::to_string(base + i);
      s += "\n";
    }
    base += o.points.size();
  }
  return s;
}

std::string encodeVtk(const std::vector<ExportObject>& objects, const std::string& units) {
  std::size_t np = 0, nv = 0, nv_size = 0, nl = 0, nl_size = 0, nf = 0;
  for (const auto& o : objects) {
    np += o.mesh.vertices.size() + o.polyline.size() + o.points.size();
    nf += o.mesh.triangles.size();
    if (!o.points.empty()) {
      ++nv;
      nv_size += 1 + o.points.size();
    }
    if (o.polyline.size() >= 2) {
      ++nl;
      nl_size += 1 + o.polyline.size();
    }
  }
  std::string title = "cannula export, units " + units + ", object_id:";
  for (std::size_t i = 0; i < objects.size(); ++i)
    title += " " + std::to_string(i) + "=" + objects[i].name;
  if (title.size() > 255) title.resize(255);
  std::string s = "# vtk DataFile Version 3.0\n" + title + "\nASCII\nDATASET POLYDATA\nPOINTS " +
                  std::to_string(np) + " double\n";
  for (const auto& o : objects) {
    for (const auto& p : o.mesh.vertices) s += point(p) + "\n";
    for (const auto& p : o.polyline) s += point(p) + "\n";
    for (const auto& p : o.points) s += point(p) + "\n";
  }
  // Cell data follows VTK's cell order: vertices, lines, polygons.
  std::string ids;
  std::size_t base = 0;
  if (nv > 0) {
    s += "VERTICES " + std::to_string(nv) + " " + std::to_string(nv_size) + "\n";
    for (std::size_t i = 0; i < objects.size(); ++i) {
      const auto& o = objects[i];
      base += o.mesh.vertices.size() + o.polyline.size();
      if (!o.points.empty()) {
        s += std::to_string(o.points.size());
        for (std::size_t k = 0; k < o.points.size(); ++k) s += " " + std::to_string(base + k);
        s += "\n";
        ids += std::to_string(i) + "\n";
      }
      base += o.points.size();
    }
  }
  base = 0;
  if (nl > 0) {
    s += "LINES " + std::to_string(nl) + " " + std::to_string(nl_size) + "\n";
    for (std::size_t i = 0; i < objects.size(); ++i) {
      const auto& o = objects[i];
      base += o.mesh.vertices.size();
      if (o.polyline.size() >= 2) {
        s += std::to_string(o.polyline.size());
        for (std::size_t k = 0; k < o.polyline.size(); ++k) s += " " + std::to_string(base + k);
        s += "\n";
        ids += std::to_string(i) + "\n";
      }
      base += o.polyline.size() + o.points.size();
    }
  }
  if (nf > 0) {
    s += "POLYGONS " + std::to_string(nf) + " " + std::to_string(4 * nf) + "\n";
    base = 0;
    for (std::size_t i = 0; i < objects.size(); ++i) {
      const auto& o = objects[i];
      for (const auto& t : o.mesh.triangles) {
        s += "3 " + std::to_string(base + t[0]) + " " + std::to_string(base + t[1]) + " " +
             std::to_string(base + t[2]) + "\n";
        ids += std::to_string(i) + "\n";
      }
      base += o.mesh.vertices.size() + o.polyline.size() + o.points.size();
    }
  }
  if (nv + nl + nf > 0)
    s += "CELL_DATA " + std::to_string(nv + nl + nf) +
         "\nSCALARS object_id int 1\nLOOKUP_TABLE default\n" + ids;
  return s;
}

// Appends `piece`, moved by `shift`, to `into`.
void appendMesh(geometry::TriangleMesh& into, const geometry::TriangleMesh& piece,
                const Eigen::Vector3d& shift = Eigen::Vector3d::Zero()) {
  const int offset = static_cast<int>(into.vertices.size());
  for (const auto& v : piece.vertices) into.vertices.push_back(v + shift);
  for (const auto& t : piece.triangles)
    into.triangles.push_back({t[0] + offset, t[1] + offset, t[2] + offset});
}

// One sphere mesh of `rings` rings and radius r around each kept point, merged.
geometry::TriangleMesh cloudSpheres(const std::vector<Eigen::Vector3d>& points,
                                    const std::vector<std::size_t>& kept, double r, int rings) {
  const geometry::TriangleMesh unit = geometry::sphereMesh(Eigen::Vector3d::Zero(), r, rings);
  geometry::TriangleMesh out;
  out.vertices.reserve(kept.size() * unit.vertices.size());
  out.triangles.reserve(kept.size() * unit.triangles.size());
  for (const std::size_t i : kept) appendMesh(out, unit, points[i]);
  return out;
}

}  // namespace

std::optional<MeshFormat> formatFromPath(const std::string& path) {
  const std::string ext = lower(std::filesystem::path(path).extension().string());
  if (ext == ".ply") return MeshFormat::kPly;
  if (ext == ".stl") return MeshFormat::kStl;
  if (ext == ".obj") return MeshFormat::kObj;
  if (ext == ".vtk") return MeshFormat::kVtk;
  return std::nullopt;
}

bool formatHasLines(MeshFormat format) {
  return format == MeshFormat::kObj || format == MeshFormat::kVtk;
}

std::vector<ExportObject> exportObjects(const PlanView& view, const ExportOptions& options,
                                        const std::string& plan_file,
                                        std::vector<std::string>* skipped,
                                        std::vector<std::string>* warnings) {
  if (!view.plan.hasAttempt() && !options.allow_no_attempt)
    throwInputError(plan_file, "tubes", "the plan holds no configuration to export");
  std::vector<ExportObject> objects;
  std::set<std::string> used;
  const auto& arcs = view.backbone.arcs();
  // One object per tube: the surfaces of the arcs it is the outer wall of
  // (one arc per tube in the circular model, several in a physical one).
  std::vector<ExportObject> tubes(view.model.tubeCount());
  for (const auto& arc : arcs)
    appendMesh(tubes[arc.tube].mesh,
               tubeSurface(arc, 0.5 * view.diameters[arc.tube], options.tube));
  for (std::size_t i = 0; i < tubes.size(); ++i) {
    tubes[i].name = "tube_" + safeName(view.model.tube(i).name);
    if (!tubes[i].mesh.triangles.empty()) addUnique(objects, used, std::move(tubes[i]));
  }
  if (options.backbone) {
    ExportObject o;
    o.name = "backbone";
    for (const auto& arc : arcs) {
      if (!(arc.length > 0.0)) continue;
      const int n = std::max(
          1, static_cast<int>(
                 std::ceil(arc.curvature * arc.length / options.tube.max_bend_angle - 1e-9)));
      for (int k = o.polyline.empty() ? 0 : 1; k <= n; ++k)
        o.polyline.push_back(arc.point(arc.length * k / n));
    }
    if (o.polyline.size() >= 2) addUnique(objects, used, std::move(o));
  }
  if (options.obstacles) {
    for (const auto& obstacle : view.obstacles.obstacles()) {
      ExportObject o;
      o.name = "obstacle_" + safeName(obstacle->name());
      if (const auto* sphere = dynamic_cast<const geometry::Sphere*>(obstacle.get())) {
        o.mesh = geometry::sphereMesh(sphere->center(), sphere->radius(), options.sphere_rings);
      } else if (const auto* cloud =
                     dynamic_cast<const geometry::PointCloudObstacle*>(obstacle.get())) {
        const auto& points = cloud->points();
        const std::vector<std::size_t> kept = cloudSample(points.size(), options.max_cloud_points);
        o.mesh = cloudSpheres(points, kept, cloud->radius(), options.cloud_sphere_rings);
        for (const std::size_t i : kept) o.points.push_back(points[i]);
        if (kept.size() < points.size() && warnings)
          warnings->push_back("obstacle " + obstacle->name() + ": " + std::to_string(kept.size()) +
                              " of " + std::to_string(points.size()) +
                              " points exported as spheres (an even subsample in file order; "
                              "the budget is " +
                              std::to_string(options.max_cloud_points) + " points)");
      } else if (auto mesh = obstacle->boundaryMesh()) {
        o.mesh = std::move(*mesh);
      }
      if (o.mesh.triangles.empty()) {
        if (skipped) skipped->push_back(obstacle->name());
        continue;
      }
      addUnique(objects, used, std::move(o));
    }
  }
  return objects;
}

std::string encodeMeshes(const std::vector<ExportObject>& objects, MeshFormat format,
                         const std::string& units) {
  switch (format) {
    case MeshFormat::kPly:
      return encodePly(objects, units);
    case MeshFormat::kStl:
      return encodeStl(objects, units);
    case MeshFormat::kObj:
      return encodeObj(objects, units);
    case MeshFormat::kVtk:
      return encodeVtk(objects, units);
  }
  return {};
}

std::vector<std::pair<std::string, std::string>> exportFiles(
    const std::string& path, const std::vector<ExportObject>& objects, MeshFormat format,
    const std::string& units, bool split) {
  std::vector<std::pair<std::string, std::string>> files;
  if (!split) {
    files.emplace_back(path, encodeMeshes(objects, format, units));
    return files;
  }
  const std::filesystem::path p(path);
  for (const auto& o : objects) {
    const std::filesystem::path file =
        p.parent_path() / (p.stem().string() + "." + o.name + p.extension().string());
    files.emplace_back(file.string(), encodeMeshes({o}, format, units));
  }
  return files;
}

}  // namespace cannula::visual
