// The reference CSV format (cablecue/formats/reference_csv.hpp): a round trip through the
// writer, every malformed file refused with its source, line, what was expected and what was
// found, and the resampling onto the controller's grid.
#include "cablecue/formats/reference_csv.hpp"

#include <gtest/gtest.h>

#include <sstream>
#include <string>

namespace cablecue::formats {
namespace {

std::string header() {
  return std::string(kReferenceHeader) + "\n";
}

/// The error of reading `text` as "r.csv" (the test fails if it is accepted).
std::string refusal(const std::string& text) {
  std::istringstream in(text);
  ReferenceSignal s;
  std::string error;
  EXPECT_FALSE(read_reference_csv(in, "r.csv", s, error)) << text;
  return error;
}

TEST(ReferenceCsv, RoundTripsWithCommentsAndSixDecimals) {
  ReferenceSignal s;
  s.t = {0.0, 0.02, 0.04};
  s.y = control::ReferenceHorizon::Zero(kNy, 3);
  s.y(2, 0) = -9.81;
  s.y(0, 1) = 1.23456789;
  s.y(5, 2) = -1e-9;  // prints as zero, without a sign
  s.comments = {"first comment", "second"};
  std::stringstream io;
  write_reference_csv(io, s);
  EXPECT_EQ(io.str(), "# first comment\n# second\n" + header() +
                          "0.000000,0.000000,0.000000,-9.810000,0.000000,0.000000,0.000000\n"
                          "0.020000,1.234568,0.000000,0.000000,0.000000,0.000000,0.000000\n"
                          "0.040000,0.000000,0.000000,0.000000,0.000000,0.000000,0.000000\n");
  ReferenceSignal back;
  std::string error;
  ASSERT_TRUE(read_reference_csv(io, "io", back, error)) << error;
  EXPECT_EQ(back.source, "io");
  EXPECT_EQ(back.t, s.t);
  EXPECT_LT((back.y - s.y).cwiseAbs().maxCoeff(), 5.0001e-7);
  EXPECT_EQ(back.comments, s.comments);
}

TEST(ReferenceCsv, RefusesMalformedFilesNamingLineExpectedAndGot) {
  const std::string h = header();
  EXPECT_EQ(refusal("t,f_x\n0,1\n"),
            "r.csv:1: expected the header 't,f_x,f_y,f_z,omega_x,omega_y,omega_z', got 't,f_x'");
  EXPECT_EQ(refusal("# only a comment\n"),
            "r.csv:1: expected the header 't,f_x,f_y,f_z,omega_x,omega_y,omega_z', got the end "
            "of the file");
  EXPECT_EQ(refusal(h), "r.csv:1: expected at least one sample, got the end of the file");
  EXPECT_EQ(refusal("# c\n" + h + "0,0,0,-9.81,0,0\n"), "r.csv:3: expected 7 fields, got 6");
  EXPECT_EQ(refusal(h + "0,0,0,-9.81,0,0,0,1\n"), "r.csv:2: expected 7 fields, got more");
  EXPECT_EQ(refusal(h + "0,nan,0,-9.81,0,0,0\n"),
            "r.csv:2: field 2: expected a finite number, got 'nan'");
  EXPECT_EQ(refusal(h + "0,0,,-9.81,0,0,0\n"),
            "r.csv:2: field 3: expected a finite number, got ''");
  EXPECT_EQ(refusal(h + "0,0,0,-9.81,0,0,0\n\n0,0,0,-9.81,0,0,0\n"),
            "r.csv:4: field 1: expected t > 0 (t must increase), got 0");
  EXPECT_EQ(refusal(h + "0,0,0,-981,0,0,0\n"),
            "r.csv:2: field 4: expected |value| <= 100, got -981");
  EXPECT_EQ(refusal(h + "0,0,0,-9.81,0,0,25\n"),
            "r.csv:2: field 7: expected |value| <= 20, got 25");
}

TEST(ReferenceCsv, NamesAFileThatCannotBeOpened) {
  ReferenceSignal s;
  std::string error;
  EXPECT_FALSE(read_reference_csv(std::filesystem::path("/nonexistent-dir/r.csv"), s, error));
  EXPECT_EQ(error, "/nonexistent-dir/r.csv: cannot open the reference file");
}

TEST(ReferenceCsv, ResamplesLinearlyOntoTheGrid) {
  ReferenceSignal s;
  s.t = {0.0, 0.1};
  s.y = control::ReferenceHorizon::Zero(kNy, 2);
  s.y(0, 1) = 1.0;
  const control::ReferenceHorizon g = resample(s, 0.0, 0.05, 4);
  EXPECT_DOUBLE_EQ(g(0, 0), 0.0);
  EXPECT_DOUBLE_EQ(g(0, 1), 0.5);
  EXPECT_DOUBLE_EQ(g(0, 2), 1.0);
  EXPECT_DOUBLE_EQ(g(0, 3), 1.0);  // held at the end
  EXPECT_EQ(grid_points(s, 0.05), 3);
}

}  // namespace
}  // namespace cablecue::formats
