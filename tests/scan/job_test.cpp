// Job documents: the shipped example parses; missing, out-of-range and unknown fields are refused
// with a message naming the field, before anything runs.
#include <gtest/gtest.h>

#include "afm/scan/job.hpp"
#include "afm/scan/sim.hpp"

using namespace afm;
using namespace afm::scan;

namespace {
Json Example() {
  auto j = ReadJsonFile(std::string(AFM_SOURCE_DIR) + "/examples/jobs/calibration-steps.json");
  EXPECT_TRUE(j.ok()) << j.message();
  return *j;
}
std::string Refusal(const Json& j) {
  auto job = Job::FromJson(j, "job");
  if (!job.ok()) return job.message();
  auto s = Configure(*job);
  return s.ok() ? std::string() : s.message();
}
}  // namespace

TEST(Job, ExampleParsesAndConfigures) {
  auto job = Job::FromJson(Example(), "job");
  ASSERT_TRUE(job.ok()) << job.message();
  EXPECT_EQ(job->profile_name, "thesis-rig");
  EXPECT_EQ(job->scan.lines, 64);
  EXPECT_EQ(job->scan.pixels, 128);
  EXPECT_DOUBLE_EQ(job->scan.speed_m_s, 10e-6);
  EXPECT_EQ(job->seed, 1u);
  auto s = Configure(*job);
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_EQ(s->controller->name(), "i");
}

TEST(Job, RefusesNamingTheField) {
  struct Case {
    std::string json_pointer;  // field to change ("" = remove `remove`)
    Json value;
    std::string remove;
    std::string expect;  // substring of the message
  };
  const std::vector<Case> cases = {
      {"", nullptr, "seed", "job.seed"},
      {"", nullptr, "controller", "job.controller"},
      {"", nullptr, "scan", "job.scan"},
      {"/schema", "afm-job/2", "", "job.schema"},
      {"/scan/lines", 0, "", "job.scan.lines"},
      {"/scan/pixels", 100000, "", "job.scan.pixels"},
      {"/scan/speed_um_s", -3, "", "job.scan.speed_um_s"},
      {"/scan/colour", "red", "", "job.scan.colour"},
      {"/bogus", 1, "", "job.bogus"},
      {"/seed", 1.5, "", "job.seed"},
      {"/setpoint/psd_V", 50, "", "job.setpoint.psd_V"},
      {"/engage/speed_um_s", 0, "", "job.engage.speed_um_s"},
      {"/controller/name", "nonexistent", "", "job.controller"},
      {"/controller/params/ki", -1, "", "job.controller.params.ki"},
      {"/controller/params/kii", 1, "", "job.controller.params.kii"},
      {"/options/variable_speed", Json{{"beta1", 2.0}}, "", "job.options.variable_speed.beta1"},
      {"/options/feedforward", Json{{"gain", 5.0}}, "", "job.options.feedforward.gain"},
      {"/options/creep_compensation", true, "", "job.options.creep_compensation"},
      {"/profile", "no-such-profile", "", "job.profile"},
      {"/sample", Json{{"builtin", "no-such-sample"}}, "", "job.sample"},
  };
  for (const Case& c : cases) {
    Json j = Example();
    if (!c.remove.empty())
      j.erase(c.remove);
    else
      j[Json::json_pointer(c.json_pointer)] = c.value;
    const std::string msg = Refusal(j);
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.json_pointer << c.remove << ": got \"" << msg << "\"";
  }
}

TEST(Job, OptionsWrapTheControllerInSeries) {
  Json j = Example();
  j["options"]["feedforward"] = true;
  j["options"]["creep_compensation"] = Json{{"pole_hz", {0.004, 0.08, 1.6}}, {"zero_hz", {0.0045, 0.085, 1.7}}};
  auto job = Job::FromJson(j, "job");
  ASSERT_TRUE(job.ok()) << job.message();
  const Json spec = job->EffectiveControllerSpec();
  EXPECT_EQ(spec["name"], "creep_comp");
  EXPECT_EQ(spec["params"]["inner"]["name"], "feedforward");
  EXPECT_EQ(spec["params"]["inner"]["params"]["inner"]["name"], "i");
  auto s = Configure(*job);
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_EQ(s->controller->name(), "creep_comp");
}
