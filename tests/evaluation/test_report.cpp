// Report statistics against hand-computed values; output formats.
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>
#include <vector>

#include "cannula/core/error.h"
#include "cannula/evaluation/report.h"
#include "xml_check.h"

namespace cannula::evaluation {
namespace {

using io::ResultRow;

ResultRow row(const std::string& scene, long long index, bool success, double time, double cost,
              double clearance) {
  ResultRow r;
  r.scene = scene;
  r.target_index = index;
  r.success = success;
  r.time_s = time;
  r.cost = cost;
  r.min_clearance = clearance;
  return r;
}

// Scene a: times 1, 2, 6 (one failure, whose cost must not count);
// scene b: times 4, 1.
std::vector<ResultRow> rows() {
  return {row("dir/a.json", 0, true, 1.0, 0.5, 1.0), row("dir/a.json", 1, false, 2.0, 99.0, -1.0),
          row("other/b.json", 0, true, 4.0, 1.5, 0.25), row("dir/a.json", 2, true, 6.0, 1.5, 3.0),
          row("other/b.json", 1, true, 1.0, 2.5, 0.75)};
}

TEST(SampleStats, HandComputed) {
  const SampleStats s = sampleStats({4.0, 1.0, 3.0, 2.0});
  EXPECT_EQ(s.n, 4u);
  EXPECT_NEAR(s.median, 2.5, 1e-12);
  EXPECT_NEAR(s.mean, 2.5, 1e-12);
  EXPECT_NEAR(s.sd, std::sqrt(5.0 / 3.0), 1e-12);  // sum of squares 5, n - 1 = 3
  EXPECT_NEAR(s.q1, 1.75, 1e-12);
  EXPECT_NEAR(s.q3, 3.25, 1e-12);
  EXPECT_NEAR(s.min, 1.0, 0.0);
  EXPECT_NEAR(s.max, 4.0, 0.0);
  const SampleStats one = sampleStats({7.0, NAN});
  EXPECT_EQ(one.n, 1u);
  EXPECT_NEAR(one.median, 7.0, 0.0);
  EXPECT_TRUE(std::isnan(one.sd));
  EXPECT_TRUE(std::isnan(sampleStats({}).mean));
}

TEST(Median, OneDefinitionForReportAndBench) {
  EXPECT_NEAR(median({4.0, 1.0, 3.0, 2.0}), 2.5, 0.0);
  EXPECT_NEAR(median({5.0, NAN, 1.0, 3.0}), 3.0, 0.0);  // NaNs ignored, as in sampleStats
  EXPECT_TRUE(std::isnan(median({NAN})));
  for (const std::vector<double>& v : {std::vector<double>{0.1, 0.7}, {1e-3, 2.0 / 3.0, 5.0, 0.3}})
    EXPECT_EQ(median(v), sampleStats(v).median);
}

TEST(Report, PerSceneTableOneFigures) {
  const Report r = buildReport(rows());
  ASSERT_EQ(r.scenes.size(), 2u);
  const SceneReport& a = r.scenes[0];
  EXPECT_EQ(a.label, "a");
  EXPECT_EQ(a.targets, 3u);
  EXPECT_EQ(a.succeeded, 2u);
  EXPECT_NEAR(a.successRate(), 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(a.time.median, 2.0, 1e-12);
  EXPECT_NEAR(a.time.mean, 3.0, 1e-12);
  EXPECT_NEAR(a.time.sd, std::sqrt(7.0), 1e-12);  // (4 + 1 + 9) / 2
  EXPECT_NEAR(a.cost.mean, 1.0, 1e-12);           // failed row's 99 left out
  EXPECT_NEAR(a.clearance.min, 1.0, 1e-12);
  const SceneReport& b = r.scenes[1];
  EXPECT_EQ(b.label, "b");
  EXPECT_NEAR(b.time.median, 2.5, 1e-12);
  EXPECT_NEAR(b.time.sd, std::sqrt(4.5), 1e-12);
  EXPECT_EQ(r.all.targets, 5u);
  EXPECT_EQ(r.all.succeeded, 4u);
  EXPECT_NEAR(r.all.time.mean, 14.0 / 5.0, 1e-12);
  EXPECT_NEAR(r.all.cost.median, 1.5, 1e-12);
}

TEST(Report, ModelsSideBySide) {
  // The protocol planned with two models: a per-model total each, and the
  // model in every table.
  std::vector<ResultRow> rs = rows();
  for (ResultRow& r : rs) r.model = "bending";
  for (ResultRow r : rows()) {
    r.scene = "circular/" + r.scene;
    r.model = "circular";
    r.time_s *= 10.0;
    rs.push_back(r);
  }
  const Report r = buildReport(rs);
  ASSERT_EQ(r.scenes.size(), 4u);
  EXPECT_EQ(r.scenes[0].model, "bending");
  EXPECT_EQ(r.scenes[3].model, "circular");
  ASSERT_EQ(r.models.size(), 2u);
  EXPECT_EQ(r.models[0].label, "all bending");
  EXPECT_EQ(r.models[1].label, "all circular");
  for (const SceneReport& m : r.models) {
    EXPECT_EQ(m.targets, 5u);
    EXPECT_EQ(m.succeeded, 4u);
    EXPECT_NEAR(m.cost.median, 1.5, 1e-12);  // of 0.5, 1.5, 1.5, 2.5
  }
  EXPECT_NEAR(r.models[0].time.median, 2.0, 1e-12);  // of 1, 2, 4, 6, 1
  EXPECT_NEAR(r.models[1].time.median, 20.0, 1e-12);
  EXPECT_EQ(r.all.targets, 10u);
  EXPECT_EQ(r.all.model, "");
  const std::string text = reportText(r);
  EXPECT_NE(text.find("all bending"), std::string::npos);
  EXPECT_NE(text.find("all circular"), std::string::npos);
  const std::string csv = reportCsv(r);
  EXPECT_NE(csv.find(",model\n"), std::string::npos);
  EXPECT_NE(csv.find("all circular,5,4,"), std::string::npos);
  // One model: no per-model rows; "all" names it. Rows without a model
  // (written before plans named one) are circular.
  const Report one = buildReport(rows());
  EXPECT_TRUE(one.models.empty());
  EXPECT_EQ(one.all.model, "circular");
  ResultRow mixed = rows()[0];
  mixed.target_index = 7;
  mixed.model = "cosserat";
  std::vector<ResultRow> with_mixed = rows();
  with_mixed.push_back(mixed);
  EXPECT_EQ(buildReport(with_mixed).scenes[0].model, "mixed");
}

TEST(Report, DuplicateRowsAreBadInput) {
  auto r = rows();
  r.push_back(row("dir/a.json", 1, true, 1.0, 1.0, 1.0));
  EXPECT_THROW(buildReport(r), InputError);
}

TEST(Report, SameStemsGetFullPathsAsLabels) {
  const Report r =
      buildReport({row("x/s.json", 0, true, 1, 1, 1), row("y/s.json", 0, true, 1, 1, 1)});
  EXPECT_EQ(r.scenes[0].label, "x/s.json");
  EXPECT_EQ(r.scenes[1].label, "y/s.json");
}

TEST(Report, CsvHasAHeaderAndOneLinePerSceneAndAll) {
  const std::string csv = reportCsv(buildReport(rows()));
  std::istringstream in(csv);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[0].substr(0, 37), "scene,targets,succeeded,success_rate,");
  EXPECT_EQ(lines[1].substr(0, 26), "dir/a.json,3,2,0.666666667");
  EXPECT_EQ(lines[3].substr(0, 10), "all,5,4,0.");
  // Fields per line equal the header's.
  auto fields = [](const std::string& l) { return std::count(l.begin(), l.end(), ','); };
  for (const auto& l : lines) EXPECT_EQ(fields(l), fields(lines[0])) << l;
}

TEST(Report, MarkdownAndTextTables) {
  const Report r = buildReport(rows());
  const std::string md = reportMarkdown(r);
  EXPECT_NE(md.find("| a | circular | 3 | 66.7% | 2.000 | 3.000 | 2.646 |"), std::string::npos)
      << md;
  EXPECT_NE(md.find("| **all** |"), std::string::npos);
  const std::string text = reportText(r);
  EXPECT_NE(text.find("time median (s)"), std::string::npos);
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 5);  // header, rule, a, b, all
}

TEST(Report, SvgIsWellFormedXmlWithOneMarkPerTarget) {
  const std::string svg = reportSvg(buildReport(rows()));
  std::string error;
  EXPECT_TRUE(test::wellFormedXml(svg, &error)) << error;
  auto count = [&](const std::string& s) {
    std::size_t n = 0;
    for (auto p = svg.find(s); p != std::string::npos; p = svg.find(s, p + 1)) ++n;
    return n;
  };
  EXPECT_EQ(count("<circle "), 4u);            // successful targets
  EXPECT_EQ(count("stroke=\"#d62728\""), 1u);  // the failed one
  EXPECT_NE(svg.find("viewBox=\"0 0 "), std::string::npos);
  EXPECT_EQ(svg.find("<script"), std::string::npos);
  EXPECT_EQ(svg.find("href"), std::string::npos);  // self-contained
  // A label needing escapes stays well formed.
  const std::string odd = reportSvg(buildReport({row("a&b<c>.json", 0, true, 1, 1, 1)}));
  EXPECT_TRUE(test::wellFormedXml(odd, &error)) << error;
}

TEST(ReportSvg, ControlCharactersInSceneNamesStillParse) {
  // Scene names are paths from the command line or a manifest: any bytes
  // but NUL. XML 1.0 forbids most control characters even as &#N; references.
  const std::string names[] = {
      "dir/a\x01"
      "b.json",
      "esc\x1b[31mred\x1b[0m.json",
      "form\x0c"
      "feed & <tag> \"q\" 'a'.json",
      "bad\xC3utf8.json"};
  std::vector<ResultRow> rs;
  for (const std::string& name : names) {
    rs.push_back(row(name, 0, true, 1.0, 1.0, 1.0));
    rs.push_back(row(name, 1, false, 2.0, 1.0, 1.0));
  }
  const std::string svg = reportSvg(buildReport(rs));
  std::string error;
  EXPECT_TRUE(test::expatParses(svg, &error)) << error;
  EXPECT_EQ(svg.find('\x1b'), std::string::npos);
  EXPECT_NE(svg.find("esc[31mred[0m"), std::string::npos);
  EXPECT_NE(svg.find("feed &amp; &lt;tag&gt;"), std::string::npos);
}

TEST(XmlCheck, RejectsBrokenXml) {
  std::string error;
  EXPECT_TRUE(
      test::wellFormedXml("<?xml version=\"1.0\"?>\n<a x=\"1\"><b/><c>t &amp; u</c></a>", &error))
      << error;
  EXPECT_FALSE(test::wellFormedXml("<a><b></a></b>", &error));
  EXPECT_FALSE(test::wellFormedXml("<a x=1/>", &error));
  EXPECT_FALSE(test::wellFormedXml("<a>&</a>", &error));
  EXPECT_FALSE(test::wellFormedXml("<a>", &error));
  EXPECT_FALSE(test::wellFormedXml("<a/><b/>", &error));
}

}  // namespace
}  // namespace cannula::evaluation
