#include "cannula/visual/plan_page.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <unordered_map>

#include "cannula/core/error.h"
#include "cannula/io/plan_io.h"
#include "cannula/kinematics/backbone.h"
#include "cannula/visual/mesh_export.h"

#ifndef CANNULA_THREE_JS_DIR
#define CANNULA_THREE_JS_DIR "/usr/share/javascript/three"
#endif

namespace cannula::visual {

namespace {

using Json = nlohmann::json;

std::string base64(const void* data, std::size_t size) {
  static const char* kDigits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* p = static_cast<const unsigned char*>(data);
  std::string out;
  out.reserve((size + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < size; i += 3) {
    const std::uint32_t v = (p[i] << 16) | (p[i + 1] << 8) | p[i + 2];
    out += kDigits[(v >> 18) & 63];
    out += kDigits[(v >> 12) & 63];
    out += kDigits[(v >> 6) & 63];
    out += kDigits[v & 63];
  }
  if (i < size) {
    const std::uint32_t v = (p[i] << 16) | (i + 1 < size ? p[i + 1] << 8 : 0);
    out += kDigits[(v >> 18) & 63];
    out += kDigits[(v >> 12) & 63];
    out += i + 1 < size ? kDigits[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

// Float32 positions and uint32 indices, little endian (x86 and ARM), base64.
Json meshJson(const geometry::TriangleMesh& mesh) {
  std::vector<float> positions;
  positions.reserve(mesh.vertices.size() * 3);
  for (const Eigen::Vector3d& v : mesh.vertices)
    for (int a = 0; a < 3; ++a) positions.push_back(static_cast<float>(v[a]));
  std::vector<std::uint32_t> indices;
  indices.reserve(mesh.triangles.size() * 3);
  for (const auto& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) indices.push_back(static_cast<std::uint32_t>(t[k]));
  return {{"positions", base64(positions.data(), positions.size() * sizeof(float))},
          {"indices", base64(indices.data(), indices.size() * sizeof(std::uint32_t))},
          {"triangles", mesh.triangles.size()}};
}

Json vec(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

// Text put inside a <script> element: "</" would end it early.
std::string scriptSafe(std::string text) {
  for (std::size_t at = text.find("</"); at != std::string::npos; at = text.find("</", at + 3))
    text.replace(at, 2, "<\\/");
  return text;
}

std::string readLibraryFile(const std::string& path) {
  std::string text;
  try {
    text = io::readFile(path);
  } catch (const InputError&) {
    throwInputError(path, "",
                    "cannot read three.js, which `cannula view` inlines into its page (Debian "
                    "package libjs-three; another folder: CANNULA_THREE_JS)");
  }
  if (text.empty()) throwInputError(path, "", "is empty (expected three.js)");
  return text;
}

struct ClusterKey {
  std::int64_t x, y, z;
  bool operator==(const ClusterKey& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct ClusterHash {
  std::size_t operator()(const ClusterKey& k) const {
    return static_cast<std::size_t>(k.x * 73856093LL ^ k.y * 19349663LL ^ k.z * 83492791LL);
  }
};

geometry::TriangleMesh clustered(const geometry::TriangleMesh& mesh, const Eigen::Vector3d& lo,
                                 double cell) {
  std::unordered_map<ClusterKey, int, ClusterHash> cluster_of;
  std::vector<int> remap(mesh.vertices.size());
  std::vector<Eigen::Vector3d> sums;
  std::vector<int> counts;
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3d c = ((mesh.vertices[i] - lo) / cell).array().floor();
    const ClusterKey key{static_cast<std::int64_t>(c.x()), static_cast<std::int64_t>(c.y()),
                         static_cast<std::int64_t>(c.z())};
    auto [it, added] = cluster_of.emplace(key, static_cast<int>(sums.size()));
    if (added) {
      sums.push_back(Eigen::Vector3d::Zero());
      counts.push_back(0);
    }
    remap[i] = it->second;
    sums[static_cast<std::size_t>(it->second)] += mesh.vertices[i];
    ++counts[static_cast<std::size_t>(it->second)];
  }
  geometry::TriangleMesh out;
  out.vertices.resize(sums.size());
  for (std::size_t c = 0; c < sums.size(); ++c) out.vertices[c] = sums[c] / counts[c];
  std::set<std::array<int, 3>> seen;
  for (const auto& t : mesh.triangles) {
    const std::array<int, 3> m{remap[static_cast<std::size_t>(t[0])],
                               remap[static_cast<std::size_t>(t[1])],
                               remap[static_cast<std::size_t>(t[2])]};
    if (m[0] == m[1] || m[1] == m[2] || m[0] == m[2]) continue;
    // The same triangle in either winding counts once (a fold of the mesh).
    std::array<int, 3> sorted = m;
    std::sort(sorted.begin(), sorted.end());
    if (!seen.insert(sorted).second) continue;
    out.triangles.push_back(m);
  }
  return out;
}

const char* kPage = R"PAGE(<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>@TITLE@</title>
<script>
window.cannulaErrors = [];
window.addEventListener('error', function (e) { window.cannulaErrors.push(String(e.message)); });
(function () { var e = console.error; console.error = function () {
  window.cannulaErrors.push(Array.prototype.join.call(arguments, ' ')); e.apply(console, arguments); }; })();
</script>
<style>
html, body { margin: 0; height: 100%; overflow: hidden; font: 13px/1.35 system-ui, sans-serif; color: #222; }
#view { position: absolute; inset: 0; }
#panel { position: absolute; top: 8px; left: 8px; max-width: 330px; max-height: calc(100% - 16px); overflow: auto;
  background: rgba(255,255,255,0.92); border: 1px solid #ccc; border-radius: 6px; padding: 8px 10px; }
#panel h1 { font-size: 15px; margin: 0 0 4px; }
#panel table { border-collapse: collapse; margin: 4px 0; }
#panel td { padding: 1px 6px 1px 0; vertical-align: top; }
#panel .ok { color: #1a7f37; font-weight: 600; } #panel .failed { color: #c62828; font-weight: 600; }
#panel label { display: block; padding-left: 20px; text-indent: -20px; }
#panel .swatch { display: inline-block; width: 10px; height: 10px; margin-right: 4px; border: 1px solid #888; }
#panel .note { color: #555; font-size: 12px; margin-top: 4px; }
</style></head>
<body data-status="loading">
<div id="view"></div>
<div id="panel"><h1 id="title"></h1><div id="status"></div><table id="numbers"></table>
<div id="toggles"></div><div id="notes"></div>
<div class="note">Drag: orbit. Wheel: zoom. Right-drag or shift-drag: pan.</div></div>
<script>@THREE@</script>
<script>@ORBIT@</script>
<script id="cannula-data" type="application/json">@DATA@</script>
<script>
(function () {
'use strict';
var data = JSON.parse(document.getElementById('cannula-data').textContent);
var plan = data.plan, units = data.units;
function bytes(b64) { var s = atob(b64), a = new Uint8Array(s.length);
  for (var i = 0; i < s.length; ++i) a[i] = s.charCodeAt(i); return a.buffer; }
function fmt(v, d) { return (typeof v === 'number' && isFinite(v)) ? v.toFixed(d) : 'none'; }
function el(tag, text, cls) { var e = document.createElement(tag); if (text !== undefined) e.textContent = text;
  if (cls) e.className = cls; return e; }

document.getElementById('title').textContent = data.title;
var ok = plan.status === 'success';
var st = document.getElementById('status');
st.appendChild(el('span', ok ? 'valid plan' : 'failed', ok ? 'ok' : 'failed'));
if (plan.reason) st.appendChild(el('div', plan.reason, 'note'));
var rows = [['tip error', fmt(plan.tip_error, 4) + ' ' + units + ' (tolerance ' + data.tolerance + ')'],
  ['min clearance', fmt(plan.min_clearance, 3) + ' ' + units + (plan.closest_obstacle ? ' (' + plan.closest_obstacle + ')' : '')],
  ['cost', fmt(plan.cost, 5)], ['time', fmt(plan.time_s * 1000, 1) + ' ms'],
  ['method', (plan.method || '') + (plan.model ? ', ' + plan.model + ' model' : '')]];
(plan.tubes || []).forEach(function (t, i) {
  rows.push([data.tube_names[i] || ('tube ' + i), fmt(t.length, 2) + ' ' + units + ', ' + fmt(t.rotation * 180 / Math.PI, 1) + ' deg']); });
var table = document.getElementById('numbers');
rows.forEach(function (r) { var tr = el('tr'); tr.appendChild(el('td', r[0])); tr.appendChild(el('td', r[1])); table.appendChild(tr); });

var renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
var host = document.getElementById('view');
renderer.setSize(host.clientWidth, host.clientHeight);
host.appendChild(renderer.domElement);
var scene = new THREE.Scene();
scene.background = new THREE.Color(0xffffff);
var lo = new THREE.Vector3().fromArray(data.box[0]), hi = new THREE.Vector3().fromArray(data.box[1]);
var centre = lo.clone().add(hi).multiplyScalar(0.5), size = Math.max(hi.clone().sub(lo).length(), 1e-9);
var camera = new THREE.PerspectiveCamera(40, host.clientWidth / host.clientHeight, size * 1e-3, size * 100);
var toward = new THREE.Vector3().fromArray(data.start.direction).normalize();
var side = Math.abs(toward.z) < 0.9 ? new THREE.Vector3(0, 0, 1) : new THREE.Vector3(1, 0, 0);
camera.up.copy(toward.clone().negate().cross(side).cross(toward).normalize().negate());
camera.position.copy(centre).add(side.clone().multiplyScalar(size * 1.35)).add(toward.clone().multiplyScalar(-size * 0.2));
// The scene's centre in the middle of what the panel leaves free.
var panel = document.getElementById('panel');
function frame() {
  var w = host.clientWidth, h = host.clientHeight, shift = Math.min(panel.offsetWidth + 16, w * 0.5) / 2;
  camera.aspect = w / h;
  camera.setViewOffset(w, h, -shift, 0, w, h);
  camera.updateProjectionMatrix();
}
frame();
var controls = new THREE.OrbitControls(camera, renderer.domElement);
controls.target.copy(centre);
controls.screenSpacePanning = true;
controls.update();
scene.add(new THREE.AmbientLight(0xffffff, 0.45));
var light = new THREE.DirectionalLight(0xffffff, 0.7);
camera.add(light); light.position.set(1, 1, 2); scene.add(camera);

function meshGeometry(m) {
  var g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(new Float32Array(bytes(m.positions)), 3));
  g.setIndex(new THREE.BufferAttribute(new Uint32Array(bytes(m.indices)), 1));
  g.computeVertexNormals();
  return g;
}
var groups = [];
function toggle(name, colour, objects, key) {
  var label = el('label'), box = el('input');
  box.type = 'checkbox'; box.checked = true;
  box.addEventListener('change', function () { objects.forEach(function (o) { o.visible = box.checked; }); draw(); });
  label.appendChild(box);
  var sw = el('span', '', 'swatch'); sw.style.background = colour; label.appendChild(sw);
  label.appendChild(document.createTextNode(name));
  document.getElementById('toggles').appendChild(label);
  groups.push({ name: name, key: key, objects: objects, box: box });
}
data.obstacles.forEach(function (o) {
  var mat = new THREE.MeshLambertMaterial({ color: o.colour, transparent: true, opacity: 0.4,
    side: THREE.DoubleSide, depthWrite: false });
  var mesh = new THREE.Mesh(meshGeometry(o.mesh), mat);
  mesh.renderOrder = 2;
  scene.add(mesh);
  toggle(o.name + ' (' + o.mesh.triangles.toLocaleString('en') + ' triangles' + (o.decimated ? ', decimated' : '') + ')', o.colour, [mesh], o.name);
});
var tubes = [];
data.tubes.forEach(function (t) {
  var mesh = new THREE.Mesh(meshGeometry(t.mesh), new THREE.MeshPhongMaterial({ color: t.colour, shininess: 40 }));
  mesh.renderOrder = 1;
  scene.add(mesh); tubes.push(mesh);
});
if (tubes.length) toggle('tubes (' + data.tubes.map(function (t) { return t.name + ' ' + fmt(t.diameter, 2) + ' ' + units; }).join(', ') + ' diameter)', data.tubes[0].colour, tubes, 'tubes');
if (data.backbone.length > 1) {
  var pts = data.backbone.map(function (p) { return new THREE.Vector3().fromArray(p); });
  var line = new THREE.Line(new THREE.BufferGeometry().setFromPoints(pts), new THREE.LineBasicMaterial({ color: 0x333333 }));
  scene.add(line); toggle('backbone', '#333333', [line], 'backbone');
}
var mark = size * 0.008;
var target = new THREE.Mesh(new THREE.SphereGeometry(mark, 16, 12), new THREE.MeshBasicMaterial({ color: 0xd62728 }));
target.position.fromArray(data.target);
var tolerance = new THREE.Mesh(new THREE.SphereGeometry(data.tolerance, 24, 16),
  new THREE.MeshBasicMaterial({ color: 0xd62728, wireframe: true, transparent: true, opacity: 0.35 }));
tolerance.position.fromArray(data.target);
scene.add(target); scene.add(tolerance);
toggle('target and its tolerance sphere (' + data.tolerance + ' ' + units + ')', '#d62728', [target, tolerance], 'target');
var objs = [];
if (data.tip) { var tip = new THREE.Mesh(new THREE.SphereGeometry(mark * 0.6, 12, 8), new THREE.MeshBasicMaterial({ color: 0x111111 }));
  tip.position.fromArray(data.tip); scene.add(tip); objs.push(tip); }
var entry = new THREE.ArrowHelper(toward, new THREE.Vector3().fromArray(data.start.position).sub(toward.clone().multiplyScalar(size * 0.08)),
  size * 0.08, 0x2ca02c, size * 0.025, size * 0.012);
scene.add(entry); objs.push(entry);
toggle('entry (arrow) and tip', '#2ca02c', objs, 'entry');
data.notes.forEach(function (n) { document.getElementById('notes').appendChild(el('div', n, 'note')); });

function draw() { renderer.render(scene, camera); }
controls.addEventListener('change', draw);
window.addEventListener('resize', function () {
  renderer.setSize(host.clientWidth, host.clientHeight); frame(); draw(); });
// #hide=tubes,vessel,...: start with those groups hidden (a group is named
// by its label's first word: an obstacle's name, tubes, backbone, target, entry).
var hide = /(?:^#|&)hide=([^&]*)/.exec(window.location.hash);
if (hide) decodeURIComponent(hide[1]).split(',').forEach(function (name) {
  groups.forEach(function (g) { if (g.key === name) { g.box.checked = false;
    g.objects.forEach(function (o) { o.visible = false; }); } }); });
draw();
window.cannulaView = { groups: groups, draw: draw, renderer: renderer, scene: scene, camera: camera };
document.body.setAttribute('data-status', window.cannulaErrors.length ? 'error' : 'drawn');
document.body.setAttribute('data-errors', window.cannulaErrors.join(' | '));
})();
</script>
</body></html>
)PAGE";

void replaceAll(std::string& text, const std::string& key, const std::string& value) {
  const std::size_t at = text.find(key);
  if (at != std::string::npos) text.replace(at, key.size(), value);
}

std::string htmlEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

const char* kTubeColours[] = {"#d95f02", "#f28e2b", "#e6ab02", "#b3591f", "#ff9f40"};
const char* kObstacleColours[] = {"#6b8fb5", "#8c9fb0", "#7f9f8f", "#9d8fb5", "#8fa9c4"};

}  // namespace

std::string defaultThreeJsFolder() { return CANNULA_THREE_JS_DIR; }

ThreeJs loadThreeJs(const std::string& folder) {
  ThreeJs js;
  js.three = readLibraryFile(folder + "/three.min.js");
  js.orbit_controls = readLibraryFile(folder + "/examples/js/controls/OrbitControls.js");
  return js;
}

geometry::TriangleMesh decimateMesh(const geometry::TriangleMesh& mesh, std::size_t max_triangles,
                                    double* cell) {
  if (cell != nullptr) *cell = 0.0;
  if (mesh.triangles.size() <= max_triangles || mesh.vertices.empty()) return mesh;
  Eigen::Vector3d lo = mesh.vertices.front(), hi = lo;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  const double extent = std::max((hi - lo).maxCoeff(), 1e-12);
  // Coarser cells give fewer triangles (not strictly, so bisect on the
  // cell count and keep the finest grid seen within the budget).
  int fine = 1 << 12, coarse = 1 << 12;
  geometry::TriangleMesh best;
  double best_cell = 0.0;
  for (;;) {
    geometry::TriangleMesh m = clustered(mesh, lo, extent / coarse);
    if (m.triangles.size() <= max_triangles || coarse == 1) {
      best = std::move(m);
      best_cell = extent / coarse;
      break;
    }
    fine = coarse;
    coarse /= 2;
  }
  while (fine - coarse > 1) {
    const int mid = (fine + coarse) / 2;
    geometry::TriangleMesh m = clustered(mesh, lo, extent / mid);
    if (m.triangles.size() <= max_triangles) {
      best = std::move(m);
      best_cell = extent / mid;
      coarse = mid;
    } else {
      fine = mid;
    }
  }
  if (cell != nullptr) *cell = best_cell;
  return best;
}

std::string renderPlanPage(const PlanView& view, const std::string& plan_file, const ThreeJs& js,
                           const PageOptions& options, PageSummary* summary) {
  ExportOptions exported;
  exported.obstacles = true;
  exported.max_cloud_points = options.max_cloud_points;
  std::vector<std::string> skipped, warnings;
  const std::vector<ExportObject> objects =
      exportObjects(view, exported, plan_file, &skipped, &warnings);
  const io::Scene& scene = view.scene;
  PageSummary out;
  out.notes = warnings;
  for (const std::string& name : skipped)
    out.notes.push_back("obstacle " + name + " has no surface to draw (not shown)");

  // The obstacles' export objects follow the tubes and the backbone, in
  // the scene's order, less the skipped ones: their names as the scene
  // gives them (export's are file-name safe).
  std::vector<std::string> obstacle_names;
  for (const auto& obstacle : view.obstacles.obstacles())
    if (std::find(skipped.begin(), skipped.end(), obstacle->name()) == skipped.end())
      obstacle_names.push_back(obstacle->name());
  // The budget shared max-min fairly: smaller surfaces are drawn whole while
  // they fit in an equal share of what is left; the larger ones split the rest.
  std::vector<std::size_t> sizes;
  for (const ExportObject& o : objects)
    if (o.name.rfind("obstacle_", 0) == 0) sizes.push_back(o.mesh.triangles.size());
  std::vector<std::size_t> order(sizes.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return sizes[a] < sizes[b] || (sizes[a] == sizes[b] && a < b);
  });
  std::vector<std::size_t> shares(sizes.size());
  std::size_t left = options.max_obstacle_triangles;
  for (std::size_t k = 0; k < order.size(); ++k) {
    const std::size_t equal = left / (order.size() - k);
    shares[order[k]] = std::min(sizes[order[k]], equal);
    left -= shares[order[k]];
  }

  Json data;
  data["title"] = scene.name + ": " + plan_file;
  data["units"] = scene.units;
  data["tolerance"] = scene.planner.tolerance;
  data["plan"] = Json::parse(io::planToJson(view.plan, scene.file));
  data["target"] = vec(view.target);
  data["start"] = {{"position", vec(scene.base.p_WB)}, {"direction", vec(scene.base.R_WB.col(2))}};
  data["box"] = Json::array({vec(view.box.min), vec(view.box.max)});
  Json tube_names = Json::array();
  for (std::size_t i = 0; i < view.model.tubeCount(); ++i)
    tube_names.push_back(view.model.tube(i).name);
  data["tube_names"] = tube_names;
  data["tip"] = view.backbone.arcs().empty() ? Json() : vec(view.backbone.tip());
  Json backbone = Json::array();
  Json tubes = Json::array(), obstacles = Json::array();
  std::size_t tube_index = 0, obstacle_index = 0;
  for (const ExportObject& o : objects) {
    if (o.name == "backbone" || !o.polyline.empty()) {
      for (const Eigen::Vector3d& p : o.polyline) backbone.push_back(vec(p));
      continue;
    }
    if (o.name.rfind("tube_", 0) == 0) {
      const std::size_t i = tube_index++;
      tubes.push_back({{"name", o.name.substr(5)},
                       {"colour", kTubeColours[i % 5]},
                       {"diameter", i < view.diameters.size() ? view.diameters[i] : 0.0},
                       {"mesh", meshJson(o.mesh)}});
      out.triangles += o.mesh.triangles.size();
      continue;
    }
    // An obstacle: drawn within its share of the budget.
    const std::size_t index = obstacle_index++;
    const std::size_t n = o.mesh.triangles.size();
    double cell = 0.0;
    const geometry::TriangleMesh drawn = decimateMesh(o.mesh, shares[index], &cell);
    const std::string name = index < obstacle_names.size()
                                 ? obstacle_names[index]
                                 : o.name.substr(std::string("obstacle_").size());
    if (drawn.triangles.size() < n) {
      std::ostringstream note;
      note << "obstacle " << name << ": " << n << " triangles drawn as " << drawn.triangles.size()
           << " (vertex clustering, cell " << cell << " " << scene.units << "; budget "
           << options.max_obstacle_triangles << " triangles for all obstacles, shared fairly)";
      out.notes.push_back(note.str());
    }
    obstacles.push_back({{"name", name},
                         {"colour", kObstacleColours[index % 5]},
                         {"decimated", drawn.triangles.size() < n},
                         {"mesh", meshJson(drawn)}});
    out.triangles += drawn.triangles.size();
  }
  data["backbone"] = backbone;
  data["tubes"] = tubes;
  data["obstacles"] = obstacles;
  data["notes"] = out.notes;

  // The page's template around the three inserted texts; each goes in
  // once, whole, so nothing inside a library is taken for a placeholder.
  const std::string page = kPage;
  const std::size_t three = page.find("@THREE@"), orbit = page.find("@ORBIT@"),
                    data_at = page.find("@DATA@");
  std::string head = page.substr(0, three);
  replaceAll(head, "@TITLE@", htmlEscape("cannula: " + scene.name));
  std::string result = head;
  result += scriptSafe(js.three);
  result += page.substr(three + 7, orbit - three - 7);
  result += scriptSafe(js.orbit_controls);
  result += page.substr(orbit + 7, data_at - orbit - 7);
  result += scriptSafe(data.dump(-1, ' ', false, Json::error_handler_t::replace));
  result += page.substr(data_at + 6);
  if (summary != nullptr) *summary = std::move(out);
  return result;
}

}  // namespace cannula::visual
