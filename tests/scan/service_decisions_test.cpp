// The command handling of afm-plant, afm-controller and afm-tuner as the decisions the services
// call (scan/plant_runs.hpp, scan/controller_commands.hpp, scan/tune_request.hpp,
// doctor/request.hpp): the plant's bounded pending runs, the arm and select refusals, the
// TuneRequest envelope and the doctor request's shape, each refusal naming its field or limit.
#include <gtest/gtest.h>

#include "afm/doctor/request.hpp"
#include "afm/scan/controller_commands.hpp"
#include "afm/scan/plant_runs.hpp"
#include "afm/scan/tune_request.hpp"

using namespace afm;
using namespace afm::scan;

TEST(PlantRuns, PendingRunsAreBoundedFifoAndCancellableBeforeTheyStart) {
  PendingRuns p(3);
  for (const char* id : {"r1", "r2", "r3"}) EXPECT_TRUE(p.Offer({id, 0, 0, "{}"}).ok());
  const Status full = p.Offer({"r4", 0, 0, "{}"});
  EXPECT_EQ(full.code(), StatusCode::kResourceExhausted);
  EXPECT_EQ(full.message(), "afm-plant holds 3 pending runs, the limit");
  EXPECT_TRUE(p.Cancel("r2"));
  EXPECT_FALSE(p.Cancel("r2"));
  EXPECT_EQ(p.Next()->run_id, "r1");
  EXPECT_EQ(p.Next()->run_id, "r3");
  EXPECT_FALSE(p.Next().has_value());
  EXPECT_EQ(PendingRuns().capacity(), PendingRuns::kDefaultCapacity);
}

TEST(ControllerCommands, ArmChecksThePeriodAndConfiguresTheSpecOrTheSelectedOne) {
  const std::string selected = R"({"name": "i", "params": {"ki": 700}})";
  for (double T : {0.0, -1.0, 1.0, std::nan("")}) {
    const auto d = ArmController({"r", "", T, 100}, selected);
    EXPECT_EQ(d.reason, "sample_period_s out of range (allowed (0, 1) s)") << T;
    EXPECT_EQ(d.controller, nullptr);
  }
  const auto by_selected = ArmController({"r", "", 1.0 / 60000, 4096}, selected);
  ASSERT_TRUE(by_selected.ok()) << by_selected.reason;
  EXPECT_EQ(by_selected.controller->name(), "i");
  EXPECT_EQ(Json::parse(by_selected.controller_json)["name"], "i");
  const auto unknown = ArmController({"r", R"({"name": "nope", "params": {}})", 1.0 / 60000, 4096}, selected);
  EXPECT_FALSE(unknown.ok());
  EXPECT_NE(unknown.reason.find("nope"), std::string::npos) << unknown.reason;
  const auto deep = ArmController({"r", std::string(100, '[') + std::string(100, ']'), 1.0 / 60000, 4096}, selected);
  EXPECT_NE(deep.reason.find("nesting depth"), std::string::npos) << deep.reason;
}

TEST(ControllerCommands, SelectIsRefusedDuringARun) {
  const std::string pi = R"({"name": "pi", "params": {"kp": 0.1, "ki": 500}})";
  EXPECT_EQ(SelectController({"q", pi}, 0.1).reason, "refused: a run is in progress (select a controller between jobs)");
  const auto d = SelectController({"q", pi}, 3.0);
  ASSERT_TRUE(d.ok()) << d.reason;
  EXPECT_EQ(d.controller->name(), "pi");
}

TEST(TuneRequest, TheEnvelopeRefusesTheIdTheKindAndTheDocumentInThatOrder) {
  EXPECT_NE(ReadTuneEnvelope({"../x", 9, "["}).message().find("request_id: '../x'"), std::string::npos);
  EXPECT_EQ(ReadTuneEnvelope({"ok", 9, "["}).message(),
            "kind: 9 (supported: TUNE_DOCTOR, TUNE_FRF, TUNE_APPROACH, TUNE_GAIN, TUNE_RAOC, TUNE_AIR, TUNE_CREEP)");
  EXPECT_NE(ReadTuneEnvelope({"ok", kTuneFrf, std::string(70, '[')}).message().find("request_json: nesting depth"), std::string::npos);
  auto doc = ReadTuneEnvelope({"ok", kTuneFrf, R"({"job": {}})"});
  ASSERT_TRUE(doc.ok());
  auto x = ReadFrfRequest(*doc);
  ASSERT_TRUE(x.ok()) << x.message();
  EXPECT_EQ(x->injection, Json::object());
  EXPECT_NE(ReadFrfRequest(Json{{"job", Json::object()}, {"extra", 1}}).message().find("request.extra"), std::string::npos);
  EXPECT_FALSE(ReadFrfRequest(Json::array()).ok());
  // TUNE_FRF's open-loop fields (thesis 6.5 step 3); TUNE_AIR's document does not have them.
  bool open_loop = false;
  Json options;
  ASSERT_TRUE(
      ReadFrfRequest(Json{{"job", Json::object()}, {"open_loop", true}, {"open_loop_options", {{"max_rounds", 2}}}}, &open_loop, &options)
          .ok());
  EXPECT_TRUE(open_loop);
  EXPECT_EQ(options, (Json{{"max_rounds", 2}}));
  EXPECT_NE(ReadFrfRequest(Json{{"job", Json::object()}, {"open_loop", "yes"}}, &open_loop, &options).message().find("request.open_loop"),
            std::string::npos);
  EXPECT_NE(ReadFrfRequest(Json{{"job", Json::object()}, {"open_loop_options", Json::object()}}, &open_loop, &options)
                .message()
                .find("request.open_loop_options: needs"),
            std::string::npos);
  EXPECT_NE(ReadFrfRequest(Json{{"job", Json::object()}, {"open_loop", true}}).message().find("request.open_loop"), std::string::npos);
  const auto plan =
      ReadExperimentPlan({Json{{"schema", "afm-job/1"}}, Json::object()}, "request", PathPolicy::Make({"/nonexistent"}, "/tmp"));
  EXPECT_NE(plan.message().find("request.job."), std::string::npos) << plan.message();
}

TEST(TuneRequest, ADoctorRequestNamesOneOfRecordingAndExperimentAndAnAllowedFile) {
  const PathPolicy files = PathPolicy::Make({AFM_TEST_DATA_DIR}, "/tmp");
  const std::string rec = std::string(AFM_TEST_DATA_DIR) + "/piezo-hysteresis-150V-1Hz/recording.json";
  auto ok = doctor::ReadDoctorRequest(Json{{"recording", rec}, {"options", {{"max_effects", 1}}}}, files);
  ASSERT_TRUE(ok.ok()) << ok.message();
  EXPECT_FALSE(ok->experiment);
  EXPECT_EQ(ok->options.max_effects, 1);
  EXPECT_NE(doctor::ReadDoctorRequest(Json::object(), files).message().find("give either"), std::string::npos);
  EXPECT_NE(doctor::ReadDoctorRequest(Json{{"recording", "/etc/hostname"}}, files).message().find("request.recording"), std::string::npos);
  EXPECT_NE(doctor::ReadDoctorRequest(Json{{"recording", rec}, {"options", {{"min_z", 1e9}}}}, files).message().find("min_z"),
            std::string::npos);
  auto x = doctor::ReadDoctorRequest(Json{{"experiment", {{"job", {{"schema", "afm-job/1"}}}}}}, files);
  ASSERT_TRUE(x.ok()) << x.message();
  EXPECT_TRUE(x->experiment);
  EXPECT_EQ(x->experiment_injection, Json::object());
  EXPECT_NE(doctor::ReadDoctorRequest(Json{{"experiment", {{"jobs", 1}}}}, files).message().find("request.experiment"), std::string::npos);
}

TEST(TuneRequests, ApproachAndGainRequestsRefuseWhatTheyDoNotKnow) {
  EXPECT_TRUE(ReadApproachRequest(Json{{"job", Json::object()}}).ok());
  EXPECT_NE(ReadApproachRequest(Json{{"job", Json::object()}, {"x", 1}}).message().find("x"), std::string::npos);
  EXPECT_FALSE(ReadApproachRequest(Json::array()).ok());
  auto g = ReadGainRequest(Json{{"job", Json::object()}});
  ASSERT_TRUE(g.ok()) << g.message();
  EXPECT_DOUBLE_EQ(g->delta, 0.4);
  EXPECT_FALSE(g->smallest_setpoint);
  EXPECT_TRUE(ReadGainRequest(Json{{"job", Json::object()}, {"setpoint", "smallest"}})->smallest_setpoint);
  EXPECT_NE(ReadGainRequest(Json{{"job", Json::object()}, {"setpoint", "max"}}).message().find("request.setpoint"), std::string::npos);
  // "air": 6.5 step 1 first.
  EXPECT_FALSE(ReadGainRequest(Json{{"job", Json::object()}})->air);
  EXPECT_TRUE(ReadGainRequest(Json{{"job", Json::object()}, {"air", true}})->air);
  EXPECT_TRUE(ReadRaocRequest(Json{{"job", Json::object()}, {"air", true}})->air);
  for (const Json& bad : {Json("yes"), Json(1), Json::array()})
    EXPECT_NE(ReadGainRequest(Json{{"job", Json::object()}, {"air", bad}}).message().find("request.air"), std::string::npos) << bad.dump();
  // "frf": the open-loop FRF of 6.5 step 3 instead of the closed-loop one; its options only with it.
  EXPECT_FALSE(ReadGainRequest(Json{{"job", Json::object()}})->open_loop_frf);
  auto ol = ReadGainRequest(Json{{"job", Json::object()}, {"frf", "open_loop"}, {"open_loop_options", {{"max_rounds", 2}}}});
  ASSERT_TRUE(ol.ok()) << ol.message();
  EXPECT_TRUE(ol->open_loop_frf);
  EXPECT_EQ(ol->open_loop_options, (Json{{"max_rounds", 2}}));
  for (const Json& bad : {Json("sideways"), Json(1e308), Json::array(), Json::object()})
    EXPECT_NE(ReadGainRequest(Json{{"job", Json::object()}, {"frf", bad}}).message().find("request.frf"), std::string::npos) << bad.dump();
  EXPECT_NE(
      ReadGainRequest(Json{{"job", Json::object()}, {"open_loop_options", Json::object()}}).message().find("request.open_loop_options"),
      std::string::npos);
  EXPECT_NE(ReadGainRequest(Json{{"job", Json::object()}, {"delta", 5}}).message().find("delta"), std::string::npos);
  EXPECT_NE(ReadGainRequest(Json{{"delta", 0.4}}).message().find("job"), std::string::npos);
  // TUNE_RAOC: the gain request's fields and the required frozen-loop margin, [0, 40] dB.
  EXPECT_NE(ReadGainRequest(Json{{"job", Json::object()}, {"min_gain_margin_db", 6}}).message().find("min_gain_margin_db"),
            std::string::npos);
  auto ra = ReadRaocRequest(Json{{"job", Json::object()}, {"min_gain_margin_db", 9}});
  ASSERT_TRUE(ra.ok()) << ra.message();
  EXPECT_DOUBLE_EQ(ra->min_gain_margin_db, 9);
  EXPECT_DOUBLE_EQ(ReadRaocRequest(Json{{"job", Json::object()}})->min_gain_margin_db, 6);
  const std::string bad = ReadRaocRequest(Json{{"job", Json::object()}, {"min_gain_margin_db", 1e9}}).message();
  EXPECT_NE(bad.find("request.min_gain_margin_db"), std::string::npos) << bad;
}
