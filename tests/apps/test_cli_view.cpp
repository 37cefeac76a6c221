// `cannula view` and `plan --view`: one self-contained HTML page with a 3D
// view. Opened in headless Chromium (Debian's chromium): no console error,
// and a screenshot shows the tubes (and stops showing them when the page
// hides them, so the check can fail).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "test_util.h"
#include "visual/page_data.h"
#include "visual/png_read.h"

namespace {

using cannula::test::pageData;

using cannula::test::readText;
using cannula::test::runCannula;
using cannula::test::TempDir;

const std::string kExample = std::string(CANNULA_ASSETS_DIR) + "/example/example.json";

// The page without the text of its <script> elements: what remains must
// reference nothing outside the file.
std::string withoutScripts(const std::string& page) {
  std::string out;
  std::size_t at = 0;
  for (std::size_t open = page.find("<script"); open != std::string::npos;
       open = page.find("<script", at)) {
    out += page.substr(at, open - at);
    const std::size_t close = page.find("</script>", open);
    if (close == std::string::npos) return out + "<unclosed script>";
    at = close + 9;
  }
  return out + page.substr(at);
}

std::string chromium() {
  for (const char* path : {"/usr/bin/chromium", "/usr/bin/chromium-browser"})
    if (std::filesystem::exists(path)) return path;
  return "";
}

// Runs headless Chromium on `url` with WebGL on SwiftShader (no GPU here);
// `what` is --dump-dom or --screenshot=FILE. Returns standard output.
std::string runChromium(const TempDir& dir, const std::string& what, const std::string& url) {
  const std::string out = dir.file("chromium.out"), err = dir.file("chromium.err");
  const std::string cmd = chromium() +
                          " --headless --no-sandbox --use-angle=swiftshader "
                          "--enable-unsafe-swiftshader --window-size=1000,700 "
                          "--virtual-time-budget=8000 --enable-logging=stderr --v=0 "
                          "--user-data-dir=" +
                          dir.file("profile") + " " + what + " '" + url + "' >" + out + " 2>" +
                          err + " </dev/null";
  const int status = std::system(("timeout 120 " + cmd).c_str());
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << cmd << "\n" << readText(err);
  // Chromium logs the page's console messages as "CONSOLE(line)" on stderr.
  const std::string log = readText(err);
  EXPECT_EQ(log.find("Uncaught"), std::string::npos) << log;
  return readText(out);
}

// Pixels of the tubes' orange shades (not the red target, the green entry
// or the blue-grey obstacles).
std::size_t tubePixels(const std::string& png_file) {
  cannula::test::Rgba image;
  EXPECT_TRUE(cannula::test::readPng(readText(png_file), image)) << png_file;
  std::size_t n = 0;
  for (std::size_t i = 0; i + 3 < image.pixels.size(); i += 4) {
    const double r = image.pixels[i], g = image.pixels[i + 1], b = image.pixels[i + 2];
    if (r > 100 && b < 0.45 * r && g > 0.3 * r && g < 0.9 * r) ++n;
  }
  return n;
}

class CliView : public ::testing::Test {
 protected:
  void SetUp() override {
    plan_ = dir_.file("plan.json");
    const auto r = runCannula("plan " + kExample + " -q -o " + plan_);
    ASSERT_EQ(r.code, 0) << r.err;
  }
  TempDir dir_;
  std::string plan_;
};

TEST_F(CliView, WritesOneSelfContainedPage) {
  const std::string page_file = dir_.file("plan.html");
  const auto r = runCannula("view " + plan_ + " --scene " + kExample + " -o " + page_file);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("wrote " + page_file), std::string::npos) << r.err;
  const std::string page = readText(page_file);
  // three.js and its OrbitControls are inlined: nothing is fetched.
  EXPECT_NE(page.find("OrbitControls"), std::string::npos);
  EXPECT_NE(page.find("WebGLRenderer"), std::string::npos);
  const std::string outside = withoutScripts(page);
  for (const char* reference : {"src=", "href=", "url(", "@import", "http:", "https:"})
    EXPECT_EQ(outside.find(reference), std::string::npos) << reference;
  const nlohmann::json data = pageData(page);
  ASSERT_TRUE(data.is_object());
  EXPECT_EQ(data["tubes"].size(), 3u);
  EXPECT_EQ(data["obstacles"].size(), 6u);
  EXPECT_EQ(data["plan"]["status"], "success");
  // The plan's own numbers, as the plan file has them.
  auto plan = nlohmann::json::parse(readText(plan_));
  EXPECT_EQ(data["plan"]["tubes"], plan["tubes"]);
  EXPECT_EQ(data["plan"]["cost"], plan["cost"]);
  EXPECT_EQ(data["plan"]["scene"], plan["scene"]);
  EXPECT_EQ(data["tolerance"], 0.3);
  for (const auto& t : data["tubes"]) EXPECT_GT(t["diameter"].get<double>(), 0.0);

  // plan --view writes the same kind of page beside the plan.
  const std::string beside = dir_.file("beside.html");
  const auto p =
      runCannula("plan " + kExample + " -o " + dir_.file("p2.json") + " --view " + beside);
  ASSERT_EQ(p.code, 0) << p.err;
  EXPECT_NE(p.err.find("3D view written to " + beside), std::string::npos) << p.err;
  EXPECT_EQ(pageData(readText(beside))["tubes"].size(), 3u);
}

TEST_F(CliView, BadInputIsOneLineExitTwoNothingWritten) {
  const std::string out = dir_.file("never.html");
  struct Case {
    std::string args, says;
  };
  const std::vector<Case> cases = {
      {"view " + plan_ + " --scene " + kExample + " -o " + dir_.file("never.svg"), "-o"},
      {"view " + dir_.file("missing.json") + " --scene " + kExample + " -o " + out, "missing.json"},
      {"view " + plan_ + " --scene " + kExample + " -o " + out + " --max-triangles 5",
       "--max-triangles"},
      {"plan " + kExample + " -o " + dir_.file("p.json") + " --view " + dir_.file("v.svg"),
       "--view"},
  };
  for (const Case& c : cases) {
    const auto r = runCannula(c.args);
    EXPECT_EQ(r.code, 2) << c.args << "\n" << r.err;
    EXPECT_EQ(cannula::test::splitLines(r.err).size(), 1u) << r.err;
    EXPECT_NE(r.err.find(c.says), std::string::npos) << c.args << "\n" << r.err;
  }
  // Without three.js (another folder named): the file that is missing.
  for (const std::string& command :
       {"view " + plan_ + " --scene " + kExample + " -o " + out,
        "plan " + kExample + " -o " + dir_.file("p.json") + " --view " + out}) {
    const auto r = runCannula("--version >/dev/null; CANNULA_THREE_JS=" + dir_.file("none") + " " +
                              CANNULA_EXECUTABLE + " " + command);
    EXPECT_EQ(r.code, 2) << command << "\n" << r.err;
    EXPECT_NE(r.err.find(dir_.file("none") + "/three.min.js"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("libjs-three"), std::string::npos) << r.err;
  }
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(std::filesystem::exists(dir_.file("p.json")));
}

// A large mesh is decimated to the triangle budget, and the page says so.
TEST_F(CliView, DecimatesObstaclesToTheBudget) {
  auto scene = nlohmann::json::parse(readText(kExample));
  // A finely tessellated closed box: 2 x 40 x 40 triangles per face.
  std::string off;
  const int n = 40;
  std::vector<std::array<double, 3>> v;
  std::vector<std::array<int, 3>> f;
  auto face = [&](int axis, double side) {
    const int base = static_cast<int>(v.size());
    for (int i = 0; i <= n; ++i)
      for (int j = 0; j <= n; ++j) {
        std::array<double, 3> p{};
        p[axis] = side;
        p[(axis + 1) % 3] = double(i) / n;
        p[(axis + 2) % 3] = double(j) / n;
        v.push_back({30 + p[0], 30 + p[1], 30 + p[2]});
      }
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const int a = base + i * (n + 1) + j, b = a + n + 1;
        if (side > 0) {
          f.push_back({a, b, a + 1});
          f.push_back({a + 1, b, b + 1});
        } else {
          f.push_back({a, a + 1, b});
          f.push_back({a + 1, b + 1, b});
        }
      }
  };
  for (int axis = 0; axis < 3; ++axis) {
    face(axis, 0.0);
    face(axis, 1.0);
  }
  off = "OFF\n" + std::to_string(v.size()) + " " + std::to_string(f.size()) + " 0\n";
  for (const auto& p : v)
    off += std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]) + "\n";
  for (const auto& t : f)
    off += "3 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) +
           "\n";
  dir_.write("box.off", off);
  scene["obstacles"].push_back(
      {{"type", "mesh"}, {"file", "box.off"}, {"units", "cm"}, {"name", "fine box"}});
  const std::string scene_file = dir_.write("s.json", scene.dump());
  const std::string page_file = dir_.file("box.html");
  const auto r = runCannula("view " + plan_ + " --scene " + scene_file + " -o " + page_file +
                            " --max-triangles 12000");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("note: obstacle fine box: 19200 triangles drawn as"), std::string::npos)
      << r.err;
  const nlohmann::json data = pageData(readText(page_file));
  std::size_t drawn = 0;
  for (const auto& o : data["obstacles"]) drawn += o["mesh"]["triangles"].get<std::size_t>();
  EXPECT_LE(drawn, 12000u);
  EXPECT_GT(drawn, 10000u);
  // The six spheres (1224 triangles each) fit an equal share: drawn whole.
  for (const auto& o : data["obstacles"])
    if (o["name"] != "fine box") {
      EXPECT_EQ(o["mesh"]["triangles"], 1224) << o["name"];
    }
  ASSERT_EQ(data["notes"].size(), 1u);
  EXPECT_NE(data["notes"][0].get<std::string>().find("budget 12000"), std::string::npos);
}

TEST_F(CliView, ChromiumDrawsTheTubesWithoutConsoleErrors) {
  if (chromium().empty()) {
    if (std::getenv("CANNULA_REQUIRE_CHROMIUM") != nullptr)
      FAIL() << "chromium is required (CANNULA_REQUIRE_CHROMIUM) but not installed";
    GTEST_SKIP() << "chromium is not installed (Debian package chromium)";
  }
  const std::string page_file = dir_.file("plan.html");
  ASSERT_EQ(runCannula("view " + plan_ + " --scene " + kExample + " -q -o " + page_file).code, 0);
  const std::string url = "file://" + page_file;
  const std::string dom = runChromium(dir_, "--dump-dom", url);
  EXPECT_NE(dom.find("data-status=\"drawn\""), std::string::npos) << dom.substr(0, 2000);
  EXPECT_NE(dom.find("data-errors=\"\""), std::string::npos) << dom.substr(0, 2000);

  const std::string shown = dir_.file("shown.png"), hidden = dir_.file("hidden.png");
  runChromium(dir_, "--screenshot=" + shown, url);
  runChromium(dir_, "--screenshot=" + hidden, url + "#hide=tubes");
  const std::size_t with_tubes = tubePixels(shown), without = tubePixels(hidden);
  EXPECT_GT(with_tubes, 1000u) << shown;
  EXPECT_LT(without * 20, with_tubes)
      << with_tubes << " tube pixels shown, " << without << " hidden";
}

}  // namespace
