// Status codes (core/status.hpp) and the shared number formatters (core/validate.hpp).
#include <gtest/gtest.h>

#include <cstdio>
#include <set>
#include <sstream>
#include <string>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/core/validate.hpp"

namespace afm {
namespace {

TEST(Status, OkHasCodeOkAndNoMessage) {
  const Status s = Status::Ok();
  EXPECT_TRUE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kOk);
  EXPECT_TRUE(s.message().empty());
}

TEST(Status, NamedConstructorsCarryTheirCode) {
  EXPECT_EQ(Status::InvalidArgument("x").code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(Status::OutOfRange("x").code(), StatusCode::kOutOfRange);
  EXPECT_EQ(Status::NotFound("x").code(), StatusCode::kNotFound);
  EXPECT_EQ(Status::AlreadyExists("x").code(), StatusCode::kAlreadyExists);
  EXPECT_EQ(Status::FailedPrecondition("x").code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(Status::Unavailable("x").code(), StatusCode::kUnavailable);
  EXPECT_EQ(Status::DeadlineExceeded("x").code(), StatusCode::kDeadlineExceeded);
  EXPECT_EQ(Status::Cancelled("x").code(), StatusCode::kCancelled);
  EXPECT_EQ(Status::ResourceExhausted("x").code(), StatusCode::kResourceExhausted);
  EXPECT_EQ(Status::DataLoss("x").code(), StatusCode::kDataLoss);
  EXPECT_EQ(Status::Io("x").code(), StatusCode::kIo);
  EXPECT_EQ(Status::Unimplemented("x").code(), StatusCode::kUnimplemented);
  EXPECT_EQ(Status::Internal("x").code(), StatusCode::kInternal);
  const Status s = Status::Unavailable("afm-plant is not running");
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.message(), "afm-plant is not running");
}

TEST(Status, AnErrorIsNeverOk) {
  // Make(kOk, ...) is a programming error; it must not produce an "ok" error.
  const Status s = Status::Make(StatusCode::kOk, "oops");
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kInternal);
  const Result<int> r{Status::Ok()};
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.code(), StatusCode::kInternal);
}

TEST(Status, WithPrefixKeepsTheCode) {
  const Status s = Status::NotFound("x.json: cannot open").WithPrefix("job.replay.recording");
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_EQ(s.message(), "job.replay.recording: x.json: cannot open");
  EXPECT_TRUE(Status::Ok().WithPrefix("p").ok());
}

TEST(Status, ToStringNamesEveryCodeOnce) {
  std::set<std::string> names;
  for (int c = 0; c <= static_cast<int>(StatusCode::kUnknown); ++c) {
    const std::string n = ToString(static_cast<StatusCode>(c));
    EXPECT_NE(n, "invalid_status_code") << c;
    names.insert(n);
  }
  EXPECT_EQ(names.size(), static_cast<size_t>(StatusCode::kUnknown) + 1);
  EXPECT_STREQ(ToString(StatusCode::kOk), "ok");
  EXPECT_STREQ(ToString(StatusCode::kInvalidArgument), "invalid_argument");
  EXPECT_STREQ(ToString(StatusCode::kUnavailable), "unavailable");
}

TEST(Result, ExposesTheCodeOfItsError) {
  Result<int> good = 3;
  EXPECT_EQ(good.code(), StatusCode::kOk);
  Result<int> bad = Status::DataLoss("queue file truncated");
  EXPECT_EQ(bad.code(), StatusCode::kDataLoss);
  EXPECT_EQ(bad.status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(bad.message(), "queue file truncated");
}

TEST(Status, CoreErrorSitesHaveTheirCodes) {
  EXPECT_EQ(RangeError("noise", "psd_V2_per_Hz", -1, "[0, 1]").code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ReadJsonFile("/nonexistent/afm/status_test.json").code(), StatusCode::kNotFound);
  JsonReader r(Json::array(), "job");
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
}

// The shared formatters write what printf writes (so replacing a private "%g" / stream
// formatter by them changes no byte of any output file).
TEST(FormatNumber, EqualsPrintfAndTheDefaultStream) {
  const double values[] = {0.0,     -0.0,       1.0,       -1.5,     0.1, 1e-7, 123456789.0, 3.14159265358979,
                           2.5e300, -7.25e-310, 1.0 / 3.0, 999999.5, 1e5, 1e-3, 0.000999};
  for (double v : values) {
    for (int p : {1, 2, 3, 4, 6, 9, 10, 17}) {
      char b[64];
      std::snprintf(b, sizeof b, "%.*g", p, v);
      EXPECT_EQ(FormatNumber(v, p), b) << v << " " << p;
      std::ostringstream os;
      os.precision(p);
      os << v;
      EXPECT_EQ(FormatNumber(v, p), os.str()) << v << " " << p;
    }
    std::ostringstream os;
    os << v;
    EXPECT_EQ(FormatNumber(v), os.str()) << v;
  }
  EXPECT_EQ(FormatNumber(3.14159265, 4), "3.142");
  EXPECT_EQ(FormatNumber(1e-7), "1e-07");
}

TEST(FormatFixed, EqualsPrintf) {
  const double values[] = {0.0, -0.0, 2.345, -2.355, 1e9, 0.05, 12.5, 13.5, 1e-12, -123.456789};
  for (double v : values)
    for (int d : {0, 1, 2, 3, 4, 9}) {
      char b[64];
      std::snprintf(b, sizeof b, "%.*f", d, v);
      EXPECT_EQ(FormatFixed(v, d), b) << v << " " << d;
    }
  EXPECT_EQ(FormatFixed(2.25, 1), "2.2");  // round half to even of the binary value, as printf
  EXPECT_EQ(FormatFixed(1e300, 2).size(), 304u);
}

}  // namespace
}  // namespace afm
