// The drives' data sheet (EDS/DCF, CiA 306) and the commissioning check of can.yaml against it:
// the parser's errors name file and line; each mismatch a real drive's EDS can show (not
// mappable, another size or signedness, not writable, missing, identity, limits, dummies) is one
// finding naming the object and the EDS line; the shipped EDS of the emulated drive agrees with
// the shipped can.yaml and with the emulated drive itself.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "cablecue/config/config_path.hpp"
#include "cablecue/config/configuration.hpp"
#include "cablecue/config/diagnostics.hpp"
#include "cablecue/drivers/electronic_data_sheet.hpp"
#include "cablecue/emulation/drive_emulator.hpp"
#include "cablecue/emulation/fake_can_bus.hpp"
#include "cablecue/model/winch.hpp"

namespace cablecue::drivers {
namespace {

namespace fs = std::filesystem;
const fs::path kShippedEds = fs::path(CABLECUE_SOURCE_DIR) / "data/drives/cablecue-winch-drive.eds";

std::string shipped_text() {
  std::ifstream in(kShippedEds);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// The shipped EDS with the key `key` of section `[section]` set to `value` ("" removes it;
/// a section not found fails the test).
std::string with_key(std::string text, const std::string& section, const std::string& key,
                     const std::string& value) {
  const std::size_t at = text.find("[" + section + "]\n");
  EXPECT_NE(at, std::string::npos) << section;
  if (at == std::string::npos) return text;
  std::size_t end = text.find("\n\n", at);
  if (end == std::string::npos) end = text.size() - 1;  // the last section
  const std::size_t k = text.find("\n" + key + "=", at);
  if (k != std::string::npos && k < end) {
    const std::size_t line_end = text.find('\n', k + 1);
    text.replace(k + 1, line_end - k - 1, value.empty() ? std::string() : key + "=" + value);
  } else if (!value.empty()) {
    text.insert(end, "\n" + key + "=" + value);
  }
  return text;
}

/// The shipped EDS without section `[section]`.
std::string without_section(std::string text, const std::string& section) {
  const std::size_t at = text.find("[" + section + "]\n");
  EXPECT_NE(at, std::string::npos) << section;
  if (at == std::string::npos) return text;
  text.erase(at, text.find("\n\n", at) + 2 - at);
  return text;
}

ElectronicDataSheet parsed(const std::string& text) {
  std::istringstream in(text);
  ElectronicDataSheet sheet;
  std::string error;
  EXPECT_TRUE(parse_electronic_data_sheet(in, "drive.eds", sheet, error)) << error;
  return sheet;
}

std::string parse_error(const std::string& text) {
  std::istringstream in(text);
  ElectronicDataSheet sheet;
  std::string error;
  EXPECT_FALSE(parse_electronic_data_sheet(in, "drive.eds", sheet, error));
  return error;
}

/// The line of section `[section]` in `text`, 1-based.
int line_of(const std::string& text, const std::string& section) {
  const std::size_t at = text.find("[" + section + "]\n");
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n'));
}

std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& x : v) s += x + "\n";
  return s;
}

TEST(ElectronicDataSheet, TheShippedConfigurationAgreesWithTheEmulatedDrivesSheet) {
  ElectronicDataSheet sheet;
  std::string error;
  ASSERT_TRUE(load_electronic_data_sheet(kShippedEds.string(), sheet, error)) << error;
  EXPECT_EQ(sheet.vendor_number, 0x00000CABu);
  EXPECT_EQ(sheet.product_number, 0x00001802u);
  const auto loaded = config::load_configuration(config::source_tree_config_path());
  ASSERT_TRUE(loaded.ok()) << loaded.error_text();
  CanSettings can = loaded.value().can;
  EXPECT_EQ(joined(check_against_data_sheet(can, sheet)), "");
  // With the identity expected and the drive's own RPDO timeout object written too.
  can.identity = {0x00000CAB, 0x00001802, 0x00010000};
  can.drive_rpdo_timeout_object = DriveObjectAddress{0x2000, 1, 2};
  EXPECT_EQ(joined(check_against_data_sheet(can, sheet)), "");
}

TEST(ElectronicDataSheet, TheShippedSheetDescribesTheEmulatedDrive) {
  // Every readable object of the sheet is there in the emulated drive, with the sheet's size.
  const ElectronicDataSheet sheet = parsed(shipped_text());
  emulation::FakeCanNetwork net{16};
  CanSettings settings;
  settings.node_ids = {1};
  emulation::EmulatedDrive drive(net.add_endpoint(), settings, 1, WinchParameters{},
                                 emulation::DriveOptions{});
  drive.power_on(0);
  int checked = 0;
  for (const EdsObject& o : sheet.objects) {
    if (o.access == EdsAccess::kWriteOnly) continue;
    std::uint32_t value = 0, abort = 0;
    std::uint8_t size = 0;
    ASSERT_TRUE(drive.read(o.index, o.subindex, value, size, abort))
        << std::hex << o.index << ":" << int(o.subindex) << " " << o.name << " abort " << abort;
    if (eds_type_bytes(o.data_type) != 0) {
      EXPECT_EQ(size, eds_type_bytes(o.data_type)) << std::hex << o.index << ":" << int(o.subindex);
    }
    ++checked;
  }
  EXPECT_GT(checked, 100);
  // And what the drive answers for an object the sheet does not have: no such object.
  std::uint32_t value = 0, abort = 0;
  std::uint8_t size = 0;
  EXPECT_FALSE(drive.read(0x6078, 0, value, size, abort));
  EXPECT_EQ(sheet.find(0x6078, 0), nullptr);
}

TEST(ElectronicDataSheet, EachMismatchIsOneFindingNamingTheObjectAndTheLine) {
  const CanSettings can = config::load_configuration(config::source_tree_config_path()).value().can;
  const std::string shipped = shipped_text();
  struct Case {
    std::string text;
    std::string finding;
  };
  const auto at = [&](const std::string& section) {
    return "drive.eds:" + std::to_string(line_of(shipped, section)) + " says ";
  };
  const std::vector<Case> cases = {
      {with_key(shipped, "6077", "PDOMapping", "0"),
       "0x6077:00 (can.tpdo1.fields[2]): expected a PDO-mappable object, " + at("6077") +
           "PDOMapping=0"},
      {with_key(shipped, "6071", "DataType", "0x0006"),
       "0x6071:00 (can.rpdo1.fields[1]): expected a signed object, " + at("6071") + "UNSIGNED16"},
      {with_key(shipped, "6064", "DataType", "0x0003"),
       "0x6064:00 (can.tpdo1.fields[1]): expected 4 bytes, " + at("6064") + "INTEGER16"},
      {with_key(shipped, "6040", "AccessType", "ro"),
       "0x6040:00 (can.rpdo1.fields[0]): expected a writable object, " + at("6040") +
           "AccessType=ro"},
      {with_key(shipped, "1017", "AccessType", "const"),
       "0x1017:00 (can.heartbeat_producer_ms): expected a writable object, " + at("1017") +
           "AccessType=const"},
      {without_section(shipped, "2000sub0"), "0x2000:00 (can.tpdo2.fields[1]): not in drive.eds"},
      {without_section(shipped, "1A01sub2"),
       "0x1A01:02 (can.tpdo2 mapping entry 2): not in drive.eds"},
      {with_key(shipped, "DeviceInfo", "ProductNumber", "0x00001803"), ""},  // not expected
  };
  for (const Case& c : cases) {
    const std::vector<std::string> findings = check_against_data_sheet(can, parsed(c.text));
    if (c.finding.empty()) {
      EXPECT_EQ(joined(findings), "");
    } else {
      EXPECT_EQ(joined(findings), c.finding + "\n");
    }
  }
  // The identity, once can.identity expects one.
  CanSettings expecting = can;
  expecting.identity.product_code = 0x00001802;
  EXPECT_EQ(joined(check_against_data_sheet(
                expecting, parsed(with_key(shipped, "DeviceInfo", "ProductNumber", "0x1803")))),
            "can.identity.product_code: expects 0x00001802, drive.eds [DeviceInfo] describes "
            "0x00001803\n");
}

TEST(ElectronicDataSheet, VendorObjectsAreCheckedForAccessSizeAndLimits) {
  CanSettings can = config::load_configuration(config::source_tree_config_path()).value().can;
  const std::string sheet_text =
      shipped_text() +
      "\n[2300]\nParameterName=Current limit\nObjectType=0x7\nDataType=0x0003\nAccessType=rw\n"
      "LowLimit=-100\nHighLimit=0x0064\nPDOMapping=0\n"
      "\n[2301]\nParameterName=Firmware build\nObjectType=0x7\nDataType=0x0007\nAccessType=ro\n"
      "PDOMapping=0\n";
  const ElectronicDataSheet sheet = parsed(sheet_text);
  const int line_2300 = line_of(sheet_text, "2300");
  const int line_2301 = line_of(sheet_text, "2301");
  can.drive_objects = {DriveObject{{0x2300, 0, 2}, 100, {}}};
  EXPECT_EQ(joined(check_against_data_sheet(can, sheet)), "");
  can.drive_objects = {DriveObject{{0x2300, 0, 2}, 0xFF9C, {}}};  // −100, two's complement
  EXPECT_EQ(joined(check_against_data_sheet(can, sheet)), "");
  can.drive_objects = {DriveObject{{0x2300, 0, 2}, 0xFF9B, {}},  // −101
                       DriveObject{{0x2300, 0, 4}, 5, {}}, DriveObject{{0x2301, 0, 4}, 1, {}},
                       DriveObject{{0x2302, 0, 1}, 1, {}}};
  EXPECT_EQ(joined(check_against_data_sheet(can, sheet)),
            "0x2300:00 (can.drive_objects[0]): value -101 outside drive.eds:" +
                std::to_string(line_2300) +
                "'s LowLimit … HighLimit -100 … 100\n"
                "0x2300:00 (can.drive_objects[1]): expected 4 bytes, drive.eds:" +
                std::to_string(line_2300) +
                " says INTEGER16\n"
                "0x2301:00 (can.drive_objects[2]): expected a writable object, drive.eds:" +
                std::to_string(line_2301) +
                " says AccessType=ro\n"
                "0x2302:00 (can.drive_objects[3]): not in drive.eds\n");
}

TEST(ElectronicDataSheet, PaddingNeedsTheDummyEntry) {
  CanSettings can = config::load_configuration(config::source_tree_config_path()).value().can;
  PdoField pad;
  pad.signal = PdoSignal::kPadding;
  pad.size_bytes = 2;
  can.rpdo1.fields.push_back(pad);
  const std::string shipped = shipped_text();
  EXPECT_EQ(joined(check_against_data_sheet(can, parsed(shipped))), "");
  EXPECT_EQ(joined(check_against_data_sheet(
                can, parsed(with_key(shipped, "DummyUsage", "Dummy0006", "0")))),
            "can.rpdo1.fields[2] (padding of 2 bytes): expected [DummyUsage] Dummy0006=1 in "
            "drive.eds\n");
}

TEST(ElectronicDataSheet, CompactArraysHaveTheirSubObjects) {
  const ElectronicDataSheet sheet = parsed(
      "[1016]\nParameterName=Consumer heartbeat time\nObjectType=0x8\nDataType=0x0007\n"
      "AccessType=rw\nCompactSubObj=3\n");
  ASSERT_NE(sheet.find(0x1016, 0), nullptr);
  EXPECT_EQ(sheet.find(0x1016, 0)->access, EdsAccess::kReadOnly);
  ASSERT_NE(sheet.find(0x1016, 3), nullptr);
  EXPECT_EQ(sheet.find(0x1016, 3)->data_type, 0x0007);
  EXPECT_EQ(sheet.find(0x1016, 3)->access, EdsAccess::kReadWrite);
  EXPECT_EQ(sheet.find(0x1016, 4), nullptr);
}

TEST(ElectronicDataSheet, ParseErrorsNameFileLineAndWhatWasExpected) {
  EXPECT_EQ(parse_error("[6040]\nDataType=0x0006\nAccessType=rx\n"),
            "drive.eds:3: [6040] AccessType: expected ro, wo, rw, rwr, rww or const, got \"rx\"");
  EXPECT_EQ(parse_error("[6040]\nDataType=six\nAccessType=rw\n"),
            "drive.eds:2: [6040] DataType: expected a data type index (e.g. 0x0007), got \"six\"");
  EXPECT_EQ(parse_error("[6040]\nDataType=0x0006\nAccessType=rw\nPDOMapping=2\n"),
            "drive.eds:4: [6040] PDOMapping: expected 0 or 1, got \"2\"");
  EXPECT_EQ(parse_error("[6040]\nAccessType=rw\n"),
            "drive.eds:1: [6040] DataType: expected a data type index, got none");
  EXPECT_EQ(parse_error("; comment\n[FileInfo]\nFileName\n"),
            "drive.eds:3: expected KEY=VALUE inside a section, got FileName");
  EXPECT_EQ(parse_error("[FileInfo\n"), "drive.eds:1: expected a section [NAME], got [FileInfo");
  EXPECT_EQ(parse_error("[6040]\nDataType=6\nAccessType=rw\n\n[6040]\nDataType=6\nAccessType=rw\n"),
            "drive.eds:5: section [6040] repeated (first at line 1)");
  EXPECT_EQ(parse_error("[6040]\nDataType=6\nAccessType=rw\nLowLimit=$NODEID\n"),
            "drive.eds:4: [6040] LowLimit: expected an integer, got \"$NODEID\"");
  EXPECT_EQ(parse_error("[DeviceInfo]\nVendorNumber=-1\n"),
            "drive.eds:2: [DeviceInfo] VendorNumber: expected an unsigned 32-bit number, got "
            "\"-1\"");
  ElectronicDataSheet sheet;
  std::string error;
  EXPECT_FALSE(load_electronic_data_sheet("/nonexistent/drive.eds", sheet, error));
  EXPECT_EQ(error, "/nonexistent/drive.eds: cannot be read");
}

TEST(ElectronicDataSheet, TheConfigurationReportsFindingsAtItsKey) {
  const fs::path dir =
      fs::temp_directory_path() / ("cablecue_test_eds_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (const auto& entry : fs::directory_iterator(config::source_tree_config_path().parent_path()))
    if (entry.path().extension() == ".yaml")
      fs::copy_file(entry.path(), dir / entry.path().filename());
  std::ofstream(dir / "drive.eds") << with_key(shipped_text(), "6077", "PDOMapping", "0");
  {
    std::ifstream in(dir / "can.yaml");
    std::stringstream text;
    text << in.rdbuf();
    std::string yaml = text.str();
    const std::string shipped_key = "eds_file: \"\"";
    ASSERT_NE(yaml.find(shipped_key), std::string::npos);
    yaml.replace(yaml.find(shipped_key), shipped_key.size(), "eds_file: drive.eds");
    std::ofstream(dir / "can.yaml") << yaml;
  }
  const auto bad = config::load_configuration(dir / "cablecue.yaml");
  ASSERT_FALSE(bad.ok());
  ASSERT_EQ(bad.errors().size(), 1u) << bad.error_text();
  const std::string message = config::format_diagnostic(bad.errors().front());
  EXPECT_NE(message.find((dir / "can.yaml").string() + ":"), std::string::npos) << message;
  EXPECT_NE(message.find("can.eds_file: 0x6077:00 (can.tpdo1.fields[2]): expected a "
                         "PDO-mappable object, " +
                         (dir / "drive.eds").string() + ":"),
            std::string::npos)
      << message;
  fs::copy_file(kShippedEds, dir / "drive.eds", fs::copy_options::overwrite_existing);
  const auto good = config::load_configuration(dir / "cablecue.yaml");
  ASSERT_TRUE(good.ok()) << good.error_text();
  EXPECT_EQ(good.value().can.eds_file, (dir / "drive.eds").string());
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cablecue::drivers
