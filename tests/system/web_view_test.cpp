// `afm web` on a running instrument (issue 15): the Python example (standard library only) drives
// the instrument through the JSON/HTTP API - submit, status on server-sent events, image lines,
// fetch, cancel - and gets afm sim's files; the served lines rebuild the job's own PNG figure byte
// for byte; a real browser (headless Chromium) shows the image of the lines received so far in
// the colours of that figure, during the job. No chromium: the browser test fails (deploy/setup.sh
// installs it), never skips.
#include "afm/scan/image_png.hpp"
#include "system_fixture.hpp"

// Last: it includes <resolv.h>, whose macro _res breaks Eigen (afm/scan headers) included after it.
#include <httplib.h>

namespace afm_system {
namespace {

const std::string kSrc = AFM_SOURCE_DIR;
const std::string kWebJobs = std::string(AFM_TEST_DATA_DIR) + "/web";

class WebView : public Instrument {
 protected:
  void TearDown() override {
    if (web_pid_ > 0) {
      kill(web_pid_, SIGTERM);
      for (int i = 0; i < 100 && kill(web_pid_, 0) == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
      if (HasFailure()) std::printf("--- afm web\n%s\n", Slurp(dir_ + "/web.log").substr(0, 4000).c_str());
    }
    Instrument::TearDown();
  }
  // Starts `afm web --port 0 ARGS` in the background; url_ from its first line.
  void StartWeb(const std::string& args) {
    const Cmd c = Sh(kBin + "/afm web --port 0 " + args + " > " + dir_ + "/web.log 2>&1 & echo $!");
    web_pid_ = std::atoi(c.out.c_str());
    ASSERT_GT(web_pid_, 0) << c.out;
    for (int i = 0; i < 200 && url_.empty(); ++i) {
      const std::string log = Slurp(dir_ + "/web.log");
      const size_t a = log.find("http://");
      if (a != std::string::npos && log.find("/ (", a) != std::string::npos) url_ = log.substr(a, log.find("/ (", a) - a);
      std::this_thread::sleep_for(std::chrono::milliseconds(25));
    }
    ASSERT_FALSE(url_.empty()) << Slurp(dir_ + "/web.log");
  }
  httplib::Client Http() {
    httplib::Client c(url_);
    c.set_read_timeout(60, 0);
    return c;
  }
  static std::string Code(const httplib::Result& r) {
    if (!r) return "(no answer)";
    const auto j = nlohmann::json::parse(r->body, nullptr, false);
    return j.is_object() && j.contains("code") ? j["code"].get<std::string>() : "(not a JSON error: " + r->body.substr(0, 80) + ")";
  }
  std::string Py(const std::string& args) {
    return "AFM_WEB_PASSWORD='correct horse' python3 " + kSrc + "/examples/web/afm_web_client.py --url " + url_ + " " + args;
  }
  // The trace lines 0..n-1 the view serves for a job, as an image (metres, row-major).
  afm::scan::Image LinesImage(const std::string& id, int n, double size_m) {
    auto r = Http().Get(("/api/jobs/" + id + "/lines").c_str());
    afm::scan::Image im;
    EXPECT_TRUE(r && r->status == 200);
    if (!r || r->status != 200) return im;
    const auto j = nlohmann::json::parse(r->body);
    im.nx = j["pixels"].get<int>();
    im.ny = n;
    im.x_real_m = im.y_real_m = size_m;
    for (int k = 0; k < n; ++k) {
      EXPECT_EQ(j["rows"][k]["line"].get<int>(), k);
      for (const auto& v : j["rows"][k]["trace"]) im.z.push_back(v.get<double>());
    }
    return im;
  }
  pid_t web_pid_ = 0;
  std::string url_;
};

TEST_F(WebView, ThePythonExampleSubmitsFollowsFetchesAndCancelsAndTheApiRefusesWhatItMust) {
  Up();
  const std::string users = dir_ + "/users.json";
  const Cmd pw = Sh("printf 'correct horse\\n' | " + kBin + "/afm web passwd " + users + " alice --iterations 1000");
  ASSERT_EQ(pw.rc, 0) << pw.out;
  StartWeb("--users " + users);
  httplib::Client h = Http();
  const httplib::Headers same_origin = {{"Origin", url_}};
  // An unauthenticated POST is refused (and nothing reaches the instrument).
  auto r = h.Post("/api/jobs", same_origin, Slurp(kJobs + "/small-steps.json"), "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 401);
  EXPECT_EQ(Code(r), "not_authenticated");
  r = h.Delete("/api/jobs/nosuch", same_origin);
  EXPECT_EQ(r->status, 401);
  // Another origin, a missing origin, a huge body, a foreign Host, traversal, unknown ids.
  r = h.Post("/api/login", {{"Origin", "http://evil.example"}}, R"({"user": "alice", "password": "correct horse"})", "application/json");
  EXPECT_EQ(Code(r), "bad_origin");
  r = h.Post("/api/jobs", std::string(3 << 20, ' '), "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 413);
  EXPECT_EQ(Code(r), "body_too_large");
  r = h.Get("/api/state", {{"Host", "rebound.example"}});
  EXPECT_EQ(Code(r), "bad_host");
  r = h.Get("/assets/../../../etc/passwd");
  ASSERT_TRUE(r);
  EXPECT_GE(r->status, 400);
  EXPECT_EQ(r->body.find("root:"), std::string::npos);
  EXPECT_EQ(Code(h.Get("/api/jobs/nosuch/result")), "unknown_job");
  EXPECT_EQ(Code(h.Get("/api/jobs/..%2f..%2fetc/lines")), "bad_job_id");
  EXPECT_EQ(Sh(Py("submit " + kJobs + "/small-steps.json")).rc, 1);  // no --user: refused, exit 1
  Cmd list = Sh(kBin + "/afm status");
  EXPECT_NE(list.out.find("no jobs"), std::string::npos) << list.out;

  // The example: submit, follow on the events, fetch; the files are afm sim's.
  const auto t0 = std::chrono::steady_clock::now();
  const Cmd py = Sh(Py("--user alice submit " + kJobs + "/medium-steps.json --id webpy --wait --out " + dir_ + "/webpy"));
  std::printf("python example: %.1f s\n%s", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), py.out.c_str());
  ASSERT_EQ(py.rc, 0) << py.out;
  const auto last = nlohmann::json::parse(py.out.substr(py.out.rfind("\n{") + 1));
  EXPECT_EQ(last["state"], "done");
  EXPECT_EQ(last["lines"], 40);
  EXPECT_EQ(last["lines_total"], 40);
  EXPECT_EQ(last["lines_from_events"], 40);  // the stream was open before the submit: every line came as an event
  ExpectSimGives(kJobs + "/medium-steps.json", "sp", "webpy");
  // The lines the view serves are the job's image: its trace_height.png again, byte for byte.
  {
    const afm::scan::Image im = LinesImage("webpy", 40, 2e-6);
    afm::scan::ImagePngOptions o;
    o.title = "trace height (thesis-rig)  2 x 2 \xc2\xb5m, 32 x 40 px";
    auto fig = afm::scan::RenderImageFigure(im, o);
    ASSERT_TRUE(fig.ok()) << fig.message();
    EXPECT_TRUE(afm::scan::PngBytesRgb(fig->rgb, fig->width, fig->height) == Slurp(dir_ + "/webpy/trace_height.png"));
  }
  const Cmd st = Sh(Py("status"));
  EXPECT_EQ(st.rc, 0) << st.out;
  EXPECT_TRUE(Has(st.out, "afm-scan")) << st.out;
  EXPECT_TRUE(Has(st.out, "webpy")) << st.out;
  // Fetch again, and cancel a running job.
  EXPECT_EQ(Sh(Py("fetch webpy --out " + dir_ + "/again")).rc, 0);
  EXPECT_TRUE(Slurp(dir_ + "/again/trace_height.gsf") == Slurp(dir_ + "/webpy/trace_height.gsf"));
  const Cmd sub = Sh(Py("--user alice submit " + kWebJobs + "/web-steps.json --id webcancel"));
  ASSERT_EQ(sub.rc, 0) << sub.out;
  ASSERT_TRUE(WaitPersistedLines("webcancel", 1, 2, 60));
  const Cmd cancel = Sh(Py("--user alice cancel webcancel"));
  EXPECT_EQ(cancel.rc, 0) << cancel.out;
  EXPECT_TRUE(Has(cancel.out, "webcancel: cancelled")) << cancel.out;
}

TEST_F(WebView, HeadlessChromiumShowsTheImageOfTheLinesReceivedSoFarDuringTheJob) {
  Up();
  StartWeb("");  // read-only
  ASSERT_EQ(Sh(kBin + "/afm submit " + kWebJobs + "/web-steps.json --id live").rc, 0);
  ASSERT_TRUE(WaitPersistedLines("live", 1, 3, 60));
  const std::string out = dir_ + "/browser";
  const Cmd b = Sh("python3 " + kSrc + "/tests/system/web_browser.py " + url_ + "/ " + out + " --wait-lines 3 --timeout 60");
  std::printf("%s", b.out.c_str());
  ASSERT_EQ(b.rc, 0) << b.out;
  const auto info = nlohmann::json::parse(Slurp(out + "/browser.json"));
  const int W = info["canvas"]["w"], H = info["canvas"]["h"];
  const std::string px = Slurp(out + "/canvas.rgb");
  ASSERT_EQ(px.size(), static_cast<size_t>(W) * H * 3);
  const int lines = 160, pixels = 32;
  ASSERT_GE(H / lines, 2) << "a canvas row per line at least 2 px high (cell centres unambiguous)";
  auto at = [&](int x, int y) {
    const size_t o = (static_cast<size_t>(y) * W + x) * 3;
    return std::array<int, 3>{static_cast<uint8_t>(px[o]), static_cast<uint8_t>(px[o + 1]), static_cast<uint8_t>(px[o + 2])};
  };
  // The lines drawn: cells not in the colour of a line not received yet (40, 60, 110).
  int drawn = 0;
  for (int r = 0; r < lines; ++r) {
    const auto c = at(W / (2 * pixels), (2 * r + 1) * H / (2 * lines));
    if (c != std::array<int, 3>{40, 60, 110}) {
      EXPECT_EQ(drawn, r) << "the lines drawn are not the first ones";
      drawn = r + 1;
    }
  }
  std::printf("lines drawn in the screenshot: %d of %d\n", drawn, lines);
  ASSERT_GE(drawn, 3);
  EXPECT_LT(drawn, lines) << "the screenshot was taken after the job's last line";
  // The DOM during the job: the progress text says scanning and how many lines it shows.
  const std::string dom = Slurp(out + "/dom.html");
  const std::string progress = info["progress"];
  EXPECT_TRUE(Has(progress, "scanning: line ")) << progress;
  EXPECT_TRUE(Has(progress, " of 160 (")) << progress;
  EXPECT_TRUE(Has(dom, "<p id=\"progress\">scanning: line ")) << dom.substr(0, 2000);
  EXPECT_TRUE(Has(dom, "<span id=\"job-id\">live</span>"));
  const int shown = std::atoi(progress.substr(progress.rfind("), ") + 3).c_str());
  EXPECT_GE(shown, drawn) << progress;  // read just after the capture: a line may have come since
  // The reference: the project's PNG figure (RenderImageFigure, as the job's trace_height.png) of
  // the lines drawn; both sampled at the centre of each data cell. Tolerance: every channel of
  // every cell within 1 level (the page computes the same levelling and colour map in JavaScript
  // on the same doubles; measured here: exact).
  afm::scan::Image im = LinesImage("live", drawn, 0);  // no physical size: no scale bar over the image
  auto fig = afm::scan::RenderImageFigure(im, afm::scan::ImagePngOptions{});
  ASSERT_TRUE(fig.ok()) << fig.message();
  int worst = 0, off = 0;
  for (int r = 0; r < drawn; ++r)
    for (int i = 0; i < pixels; ++i) {
      const auto page = at((2 * i + 1) * W / (2 * pixels), (2 * r + 1) * H / (2 * lines));
      const int fx = fig->image_x + (2 * i + 1) * fig->image_w / (2 * pixels), fy = fig->image_y + (2 * r + 1) * fig->image_h / (2 * drawn);
      const uint8_t* ref = &fig->rgb[(static_cast<size_t>(fy) * fig->width + fx) * 3];
      int d = 0;
      for (int k = 0; k < 3; ++k) d = std::max(d, std::abs(page[k] - ref[k]));
      worst = std::max(worst, d);
      off += d > 1;
    }
  std::printf("page vs figure over %d x %d cells: largest channel difference %d, cells beyond 1 level %d\n", pixels, drawn, worst, off);
  EXPECT_EQ(off, 0);
  // Done with it: the job is cancelled (the test need not wait for 160 lines).
  const Cmd c = Sh(kBin + "/afm cancel live");
  EXPECT_EQ(c.rc, 0) << c.out;
}

// The page's own write path in a real browser: log in with the form, submit the job edited in
// the form (Chromium sends the Origin, the SameSite cookie and the page's CSRF header), and the
// page follows the job it submitted to its last line.
TEST_F(WebView, InChromiumAUserLogsInAndSubmitsAJobThroughThePage) {
  Up();
  const std::string users = dir_ + "/users.json";
  ASSERT_EQ(Sh("printf 'correct horse\\n' | " + kBin + "/afm web passwd " + users + " alice --iterations 1000").rc, 0);
  StartWeb("--users " + users);
  std::string job = Slurp(kJobs + "/small-steps.json");
  job = nlohmann::json::parse(job).dump();
  {
    std::ofstream js(dir_ + "/user.js");
    js << "const $ = (id) => document.getElementById(id);\n"
          "const wait = async (f) => { for (let i = 0; i < 400 && !f(); ++i) await new Promise((r) => setTimeout(r, 50)); return f(); };\n"
          "await wait(() => $('mode').textContent === 'write');\n"
          "$('login-user').value = 'alice'; $('login-password').value = 'correct horse';\n"
          "$('login').requestSubmit();\n"
          "if (!await wait(() => !$('whoami').hidden)) return 'no login: ' + $('message').textContent;\n"
          "$('job-json').value = JSON.stringify("
       << job
       << ");\n"
          "$('job-new-id').value = 'from-browser';\n"
          "$('submit-form').requestSubmit();\n"
          "await wait(() => /accepted|:/.test($('message').textContent));\n"
          "return $('message').textContent;\n";
  }
  const Cmd b = Sh("python3 " + kSrc + "/tests/system/web_browser.py " + url_ + "/ " + dir_ +
                   "/browser --wait-lines 8 --timeout 90 --eval-file " + dir_ + "/user.js");
  std::printf("%s", b.out.c_str());
  ASSERT_EQ(b.rc, 0) << b.out;
  const auto info = nlohmann::json::parse(Slurp(dir_ + "/browser/browser.json"));
  EXPECT_EQ(info["eval"], "accepted from-browser (queue position 0)") << info.dump();
  EXPECT_TRUE(Has(info["progress"].get<std::string>(), "8 lines shown")) << info.dump();
  EXPECT_TRUE(Has(Slurp(dir_ + "/browser/dom.html"), "<span id=\"job-id\">from-browser</span>"));
  const Cmd st = Sh(kBin + "/afm status from-browser");
  EXPECT_TRUE(Has(st.out, "from-browser")) << st.out;
}

// A secure instrument (DDS Security): each web user acts with the DDS identity of the same name,
// through a participant of that identity; the view's own participant is a reader. alice's job is
// hers in afm-scan's audit log; mallory (a user too) sees neither its image nor its files and may
// not cancel it.
TEST_F(WebView, OnASecureInstrumentEachWebUserActsWithItsOwnDdsIdentity) {
  {
    std::ofstream p(dir_ + "/policy.json");
    p << R"({"schema": "afm-security-policy/1", "organization": "Test Lab", "country": "DE", "days": 2,
             "identities": {"alice": "user", "rita": "reader", "mallory": "user"}})";
  }
  Cmd c = Sh(kBin + "/afm security init " + dir_ + "/pki --policy " + dir_ + "/policy.json");
  ASSERT_EQ(c.rc, 0) << c.out;
  Up("--secure " + dir_ + "/pki");
  const std::string users = dir_ + "/users.json", ids = dir_ + "/pki/identities/";
  for (const char* u : {"alice", "mallory"}) {
    c = Sh("printf 'correct horse\\n' | " + kBin + "/afm web passwd " + users + " " + u + " --user-identity " + ids + u +
           " --iterations 1000");
    ASSERT_EQ(c.rc, 0) << c.out;
  }
  // A web user whose identity has another name is refused at start.
  c = Sh("printf 'correct horse\\n' | " + kBin + "/afm web passwd " + dir_ + "/wrong.json alice --user-identity " + ids +
         "mallory --iterations 1000");
  ASSERT_EQ(c.rc, 0) << c.out;
  c = Sh(kBin + "/afm web --port 0 --secure --users " + dir_ + "/wrong.json --identity " + ids + "rita");
  EXPECT_EQ(c.rc, 2);
  EXPECT_TRUE(Has(c.out, "must have the DDS identity of the same name")) << c.out;
  StartWeb("--secure --users " + users + " --identity " + ids + "rita");
  const Cmd py = Sh(Py("--user alice submit " + kJobs + "/small-steps.json --id sa1 --wait --timeout 180 --out " + dir_ + "/sa1"));
  ASSERT_EQ(py.rc, 0) << py.out;
  EXPECT_TRUE(Has(py.out, R"("lines_from_events": 8)")) << py.out;
  ExpectSimGives(kJobs + "/small-steps.json", "sp", "sa1");
  const std::string audit = Slurp(dir_ + "/data/audit.jsonl");
  EXPECT_TRUE(Has(audit, R"("who":"user/alice","what":"submit","job_id":"sa1","decision":"accepted")")) << audit;
  // Not logged in, or mallory: the job's id and state, not its image or files.
  EXPECT_EQ(Code(Http().Get("/api/jobs/sa1/lines")), "not_owner");
  c = Sh(Py("--user mallory fetch sa1 --out " + dir_ + "/m"));
  EXPECT_NE(c.rc, 0);
  EXPECT_TRUE(Has(c.out, "not_owner")) << c.out;
  EXPECT_FALSE(fs::exists(dir_ + "/m/trace_height.gsf"));
  c = Sh(Py("--user mallory cancel sa1"));
  EXPECT_NE(c.rc, 0);
  EXPECT_TRUE(Has(c.out, "not_owner")) << c.out;
  const auto state = nlohmann::json::parse(Http().Get("/api/state")->body);
  EXPECT_EQ(state["mode"], "secure");
  ASSERT_FALSE(state["jobs"].empty());
  EXPECT_EQ(state["jobs"][0]["owner"], "alice");
  EXPECT_FALSE(state["jobs"][0].contains("out_dir"));  // others' jobs: id, state and owner only
}

}  // namespace
}  // namespace afm_system
