#pragma once
/// @file
/// A drive's electronic data sheet (EDS, or a DCF: the same format with values, CiA 306) as the
/// commissioning check needs it, and that check: does every object `can.yaml` maps or the
/// master writes and reads at start-up exist in the drive, with the size, signedness, access and
/// PDO mapping the master relies on? A mismatch found here would otherwise show up as an SDO
/// abort at start-up, or not at all (a signed object decoded as unsigned).

#include <cstdint>
#include <istream>
#include <optional>
#include <string>
#include <vector>

#include "cablecue/drivers/can_settings.hpp"

namespace cablecue::drivers {

/// AccessType of an object (CiA 306): what an SDO and a PDO may do with it.
enum class EdsAccess : std::uint8_t {
  kReadOnly,
  kWriteOnly,
  kReadWrite,
  kReadWriteRead,
  kReadWriteWrite,
  kConstant
};

/// One object (index:subindex) of the data sheet: a VAR, or a sub-object of an ARRAY/RECORD.
struct EdsObject {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::string name;             ///< ParameterName
  std::uint16_t data_type = 0;  ///< DataType: CiA 301 type index, e.g. 0x0007 UNSIGNED32
  EdsAccess access = EdsAccess::kReadOnly;
  bool pdo_mapping = false;  ///< PDOMapping=1
  std::optional<std::int64_t> low_limit;
  std::optional<std::int64_t> high_limit;
  int line = 0;  ///< of its section header, for messages
};

/// The parts of an EDS/DCF the check reads.
struct ElectronicDataSheet {
  std::string file;
  std::optional<std::uint32_t> vendor_number;    ///< [DeviceInfo] VendorNumber
  std::optional<std::uint32_t> product_number;   ///< ProductNumber
  std::optional<std::uint32_t> revision_number;  ///< RevisionNumber
  std::vector<std::uint16_t> dummies;            ///< [DummyUsage] DummyXXXX=1
  std::vector<EdsObject> objects;
  /// The object at index:subindex, or null.
  const EdsObject* find(std::uint16_t index, std::uint8_t subindex) const;
};

/// Bytes of a CiA 301 data type (0x0001 … 0x001B) as it travels in an SDO or a PDO; 0 for
/// strings, domains and types this check does not size.
std::size_t eds_type_bytes(std::uint16_t data_type);
/// INTEGER8/16/24/32/64.
bool eds_type_signed(std::uint16_t data_type);
/// "UNSIGNED16", "INTEGER32", …, or "0xNNNN".
std::string eds_type_name(std::uint16_t data_type);

/// Parses an EDS or DCF. False, with `error` "FILE:LINE: what, expected …, got …", on a line
/// that is neither a section, a key=value nor a comment, or a value of a key the check reads
/// (ObjectType, DataType, AccessType, PDOMapping, CompactSubObj, LowLimit, HighLimit, the
/// DeviceInfo numbers) that is not what CiA 306 allows, or a section given twice. Keys the check
/// does not read are skipped: `$NODEID` expressions are allowed only there.
bool parse_electronic_data_sheet(std::istream& in, const std::string& file,
                                 ElectronicDataSheet& out, std::string& error);
/// The same from a file; false with "FILE: cannot be read" when it cannot be opened.
bool load_electronic_data_sheet(const std::string& path, ElectronicDataSheet& out,
                                std::string& error);

/// What the settings ask of a drive that its data sheet does not allow: one message per
/// finding, naming the object, what can.yaml wants of it and what the data sheet says (with
/// FILE:LINE). Empty: every object checked agrees. Checked: the identity against can.identity;
/// every mapped field of TPDO1/TPDO2 (readable, PDO-mappable, size and signedness) and RPDO1
/// (writable besides); the PDO communication and mapping objects the start-up writes; 0x1016,
/// 0x1017, 0x6060 (writable), 0x6061, 0x6076, 0x1018 (readable); can.drive_rpdo_timeout_object
/// and can.drive_objects (writable, size, value within LowLimit … HighLimit); the dummy entries
/// of padding fields ([DummyUsage]).
std::vector<std::string> check_against_data_sheet(const CanSettings& settings,
                                                  const ElectronicDataSheet& sheet);

}  // namespace cablecue::drivers
