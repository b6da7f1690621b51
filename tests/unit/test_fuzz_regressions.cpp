// Replays every file of the fuzz seed corpora (tests/fuzz/corpus/<target>) and of the crash
// regressions (tests/fuzz/regressions/<target>) through the fuzz targets' bodies, so that what a
// fuzzer once found stays fixed in every build (this one included: gcc, Release or ASan+UBSan).
// A body aborts when the code under test breaks its contract, which fails the test.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include "cablecue/config/configuration.hpp"
#include "cablecue/drivers/can_settings.hpp"
#include "fuzz_targets.hpp"

namespace cablecue::fuzz {
namespace {

namespace fs = std::filesystem;

const fs::path kFuzzDir = fs::path(CABLECUE_SOURCE_DIR) / "tests" / "fuzz";

std::vector<fs::path> files_in(const fs::path& dir) {
  std::vector<fs::path> files;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return files;
  for (const auto& entry : fs::directory_iterator(dir))
    if (entry.is_regular_file()) files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  return files;
}

std::vector<std::uint8_t> read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class FuzzReplay : public ::testing::TestWithParam<FuzzTarget> {
 protected:
  // Runs every file of `dir`; returns how many there were.
  std::size_t replay(const fs::path& dir) {
    const auto files = files_in(dir);
    for (const fs::path& file : files) {
      SCOPED_TRACE(file.string());
      const std::vector<std::uint8_t> bytes = read_bytes(file);
      EXPECT_EQ(GetParam().body(bytes.data(), bytes.size()), 0);
    }
    return files.size();
  }
};

TEST_P(FuzzReplay, SeedCorpus) {
  // The corpus is the fuzzer's starting point and a test of its own: valid and invalid inputs.
  EXPECT_GE(replay(kFuzzDir / "corpus" / GetParam().name), 10u);
}

TEST_P(FuzzReplay, CrashRegressions) {
  replay(kFuzzDir / "regressions" / GetParam().name);
}

TEST(FuzzReplay, EmptyAndTinyInputs) {
  const std::uint8_t bytes[] = {0xFF, 0x00, 0x7B};
  for (const FuzzTarget& target : kFuzzTargets)
    for (std::size_t n = 0; n <= sizeof bytes; ++n) {
      SCOPED_TRACE(std::string(target.name) + " on " + std::to_string(n) + " bytes");
      EXPECT_EQ(target.body(bytes, n), 0);
    }
}

// The fixes of the findings, stated directly (the regression files replay them through the
// targets, where the statusword one shows only under UBSan).
TEST(FuzzFindings, StatuswordAndControlwordMustBeUnsigned16WithScale1) {
  drivers::CanSettings s;
  ASSERT_TRUE(drivers::validate(s).empty());
  s.tpdo1.fields[0].size_bytes = 4;  // statusword as u32: decoded values beyond 16 bits
  EXPECT_FALSE(drivers::validate(s).empty());
  s = drivers::CanSettings{};
  s.tpdo1.fields[0].scale = 1e300;
  EXPECT_FALSE(drivers::validate(s).empty());
  s = drivers::CanSettings{};
  s.rpdo1.fields[0].is_signed = true;  // controlword
  EXPECT_FALSE(drivers::validate(s).empty());
  s = drivers::CanSettings{};
  s.tpdo2.fields[1].scale = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(drivers::validate(s).empty());
}

TEST(FuzzFindings, IncludeOfADeviceIsRefusedNotRead) {
  const fs::path dir =
      fs::temp_directory_path() / ("cablecue-fuzz-findings-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path entry = dir / "entry.yaml";
  std::ofstream(entry) << "include: /dev/zero\n";
  const auto result = config::load_configuration(entry);
  fs::remove_all(dir);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.error_text().find("/dev/zero cannot be read: not a regular file"),
            std::string::npos)
      << result.error_text();
}

INSTANTIATE_TEST_SUITE_P(Targets, FuzzReplay, ::testing::ValuesIn(kFuzzTargets),
                         [](const ::testing::TestParamInfo<FuzzTarget>& target) {
                           return std::string(target.param.name);
                         });

}  // namespace
}  // namespace cablecue::fuzz
