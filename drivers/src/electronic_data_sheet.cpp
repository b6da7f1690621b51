#include "cablecue/drivers/electronic_data_sheet.hpp"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <fstream>
#include <map>
#include <string_view>

#include "cablecue/drivers/canopen.hpp"

namespace cablecue::drivers {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

std::string upper(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return out;
}

/// CiA 306 integers: decimal, 0x hexadecimal or leading-0 octal, optionally negative.
bool parse_integer(std::string_view text, std::int64_t& value) {
  text = trim(text);
  bool negative = false;
  if (!text.empty() && (text.front() == '-' || text.front() == '+')) {
    negative = text.front() == '-';
    text.remove_prefix(1);
  }
  if (text.empty()) return false;
  int base = 10;
  if (text.size() > 2 && text[0] == '0' && (text[1] == 'x' || text[1] == 'X')) {
    base = 16;
    text.remove_prefix(2);
  } else if (text.size() > 1 && text[0] == '0') {
    base = 8;
    text.remove_prefix(1);
  }
  std::uint64_t v = 0;
  for (const char c : text) {
    int digit = -1;
    if (c >= '0' && c <= '9') digit = c - '0';
    if (c >= 'a' && c <= 'f') digit = c - 'a' + 10;
    if (c >= 'A' && c <= 'F') digit = c - 'A' + 10;
    if (digit < 0 || digit >= base) return false;
    if (v > (0xFFFFFFFFFFFFFFFFull - static_cast<std::uint64_t>(digit)) / base) return false;
    v = v * static_cast<std::uint64_t>(base) + static_cast<std::uint64_t>(digit);
  }
  if (v > 0x7FFFFFFFFFFFFFFFull) return false;
  value = negative ? -static_cast<std::int64_t>(v) : static_cast<std::int64_t>(v);
  return true;
}

bool is_hex(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
    return std::isxdigit(static_cast<unsigned char>(c)) != 0;
  });
}

struct KeyValue {
  std::string value;
  int line = 0;
};

struct Section {
  std::string name;  ///< as written
  int line = 0;
  std::map<std::string, KeyValue> keys;  ///< by upper-case key
};

const char* access_name(EdsAccess a) {
  switch (a) {
    case EdsAccess::kReadOnly:
      return "ro";
    case EdsAccess::kWriteOnly:
      return "wo";
    case EdsAccess::kReadWrite:
      return "rw";
    case EdsAccess::kReadWriteRead:
      return "rwr";
    case EdsAccess::kReadWriteWrite:
      return "rww";
    case EdsAccess::kConstant:
      return "const";
  }
  return "?";
}

bool readable(EdsAccess a) {
  return a != EdsAccess::kWriteOnly;
}
bool writable(EdsAccess a) {
  return a == EdsAccess::kWriteOnly || a == EdsAccess::kReadWrite ||
         a == EdsAccess::kReadWriteRead || a == EdsAccess::kReadWriteWrite;
}

std::string hex(std::uint32_t v, int digits) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%0*X", digits, static_cast<unsigned>(v));
  return buf;
}

std::string object_text(std::uint16_t index, std::uint8_t sub) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%04X:%02X", static_cast<unsigned>(index),
                static_cast<unsigned>(sub));
  return buf;
}

/// Reads the sections of the file; false with `error` on a malformed line.
bool read_sections(std::istream& in, const std::string& file, std::vector<Section>& sections,
                   std::string& error) {
  std::string raw;
  int line = 0;
  while (std::getline(in, raw)) {
    ++line;
    const std::string_view text = trim(raw);
    if (text.empty() || text.front() == ';' || text.front() == '#') continue;
    if (text.front() == '[') {
      if (text.back() != ']' || text.size() < 3) {
        error = file + ":" + std::to_string(line) + ": expected a section [NAME], got " +
                std::string(text);
        return false;
      }
      Section s;
      s.name = std::string(trim(text.substr(1, text.size() - 2)));
      s.line = line;
      sections.push_back(std::move(s));
      continue;
    }
    const std::size_t eq = text.find('=');
    if (eq == std::string_view::npos || sections.empty()) {
      error = file + ":" + std::to_string(line) + ": expected KEY=VALUE inside a section, got " +
              std::string(text);
      return false;
    }
    const std::string key = upper(trim(text.substr(0, eq)));
    sections.back().keys[key] = KeyValue{std::string(trim(text.substr(eq + 1))), line};
  }
  return true;
}

/// Reads the keys of one object or sub-object section into `o`.
bool read_object_keys(const Section& s, const std::string& file, EdsObject& o, std::string& error,
                      bool need_type) {
  const auto where = [&](const KeyValue& kv) { return file + ":" + std::to_string(kv.line); };
  const auto fail = [&](const KeyValue& kv, const char* key, const char* expected) {
    error = where(kv) + ": [" + s.name + "] " + key + ": expected " + expected + ", got \"" +
            kv.value + "\"";
    return false;
  };
  if (const auto it = s.keys.find("PARAMETERNAME"); it != s.keys.end()) o.name = it->second.value;
  std::int64_t v = 0;
  if (const auto it = s.keys.find("DATATYPE"); it != s.keys.end()) {
    if (!parse_integer(it->second.value, v) || v < 0 || v > 0xFFFF)
      return fail(it->second, "DataType", "a data type index (e.g. 0x0007)");
    o.data_type = static_cast<std::uint16_t>(v);
  } else if (need_type) {
    error = file + ":" + std::to_string(s.line) + ": [" + s.name +
            "] DataType: expected a data type index, got none";
    return false;
  }
  if (const auto it = s.keys.find("ACCESSTYPE"); it != s.keys.end()) {
    const std::string a = upper(it->second.value);
    if (a == "RO")
      o.access = EdsAccess::kReadOnly;
    else if (a == "WO")
      o.access = EdsAccess::kWriteOnly;
    else if (a == "RW")
      o.access = EdsAccess::kReadWrite;
    else if (a == "RWR")
      o.access = EdsAccess::kReadWriteRead;
    else if (a == "RWW")
      o.access = EdsAccess::kReadWriteWrite;
    else if (a == "CONST")
      o.access = EdsAccess::kConstant;
    else
      return fail(it->second, "AccessType", "ro, wo, rw, rwr, rww or const");
  } else if (need_type) {
    error = file + ":" + std::to_string(s.line) + ": [" + s.name +
            "] AccessType: expected ro, wo, rw, rwr, rww or const, got none";
    return false;
  }
  if (const auto it = s.keys.find("PDOMAPPING"); it != s.keys.end()) {
    if (!parse_integer(it->second.value, v) || (v != 0 && v != 1))
      return fail(it->second, "PDOMapping", "0 or 1");
    o.pdo_mapping = v == 1;
  }
  for (const auto& [key, out] :
       {std::pair{"LOWLIMIT", &o.low_limit}, std::pair{"HIGHLIMIT", &o.high_limit}}) {
    const auto it = s.keys.find(key);
    if (it == s.keys.end() || it->second.value.empty()) continue;
    if (!parse_integer(it->second.value, v))
      return fail(it->second, key[0] == 'L' ? "LowLimit" : "HighLimit", "an integer");
    *out = v;
  }
  o.line = s.line;
  return true;
}

/// A limit of the data sheet in the object's own interpretation: limits of signed types written
/// as two's complement hexadecimal (0xFF80 for −128 … ) are sign-extended.
std::int64_t as_typed(std::int64_t limit, std::uint16_t data_type) {
  const std::size_t bytes = eds_type_bytes(data_type);
  if (!eds_type_signed(data_type) || bytes == 0 || bytes >= 8) return limit;
  const std::int64_t span = std::int64_t{1} << (8 * bytes);
  return limit >= span / 2 && limit < span ? limit - span : limit;
}

}  // namespace

const EdsObject* ElectronicDataSheet::find(std::uint16_t index, std::uint8_t subindex) const {
  for (const EdsObject& o : objects)
    if (o.index == index && o.subindex == subindex) return &o;
  return nullptr;
}

std::size_t eds_type_bytes(std::uint16_t t) {
  switch (t) {
    case 0x0001:  // BOOLEAN
    case 0x0002:  // INTEGER8
    case 0x0005:  // UNSIGNED8
      return 1;
    case 0x0003:  // INTEGER16
    case 0x0006:  // UNSIGNED16
      return 2;
    case 0x0010:  // INTEGER24
    case 0x0016:  // UNSIGNED24
      return 3;
    case 0x0004:  // INTEGER32
    case 0x0007:  // UNSIGNED32
    case 0x0008:  // REAL32
      return 4;
    case 0x0011:  // REAL64
    case 0x0015:  // INTEGER64
    case 0x001B:  // UNSIGNED64
      return 8;
    default:
      return 0;
  }
}

bool eds_type_signed(std::uint16_t t) {
  return t == 0x0002 || t == 0x0003 || t == 0x0004 || t == 0x0010 || t == 0x0015;
}

std::string eds_type_name(std::uint16_t t) {
  switch (t) {
    case 0x0001:
      return "BOOLEAN";
    case 0x0002:
      return "INTEGER8";
    case 0x0003:
      return "INTEGER16";
    case 0x0004:
      return "INTEGER32";
    case 0x0005:
      return "UNSIGNED8";
    case 0x0006:
      return "UNSIGNED16";
    case 0x0007:
      return "UNSIGNED32";
    case 0x0008:
      return "REAL32";
    case 0x0009:
      return "VISIBLE_STRING";
    case 0x000A:
      return "OCTET_STRING";
    case 0x000F:
      return "DOMAIN";
    case 0x0010:
      return "INTEGER24";
    case 0x0011:
      return "REAL64";
    case 0x0015:
      return "INTEGER64";
    case 0x0016:
      return "UNSIGNED24";
    case 0x001B:
      return "UNSIGNED64";
    default:
      return hex(t, 4);
  }
}

bool parse_electronic_data_sheet(std::istream& in, const std::string& file,
                                 ElectronicDataSheet& out, std::string& error) {
  std::vector<Section> sections;
  if (!read_sections(in, file, sections, error)) return false;
  ElectronicDataSheet sheet;
  sheet.file = file;
  std::map<std::string, int> seen;
  for (const Section& s : sections) {
    const std::string name = upper(s.name);
    if (const auto [it, fresh] = seen.emplace(name, s.line); !fresh) {
      error = file + ":" + std::to_string(s.line) + ": section [" + s.name +
              "] repeated (first at line " + std::to_string(it->second) + ")";
      return false;
    }
    if (name == "DEVICEINFO") {
      for (const auto& [key, target] : {std::pair{"VendorNumber", &sheet.vendor_number},
                                        std::pair{"ProductNumber", &sheet.product_number},
                                        std::pair{"RevisionNumber", &sheet.revision_number}}) {
        const auto it = s.keys.find(upper(key));
        if (it == s.keys.end() || it->second.value.empty()) continue;
        std::int64_t v = 0;
        if (!parse_integer(it->second.value, v) || v < 0 || v > 0xFFFFFFFF) {
          error = file + ":" + std::to_string(it->second.line) + ": [DeviceInfo] " + key +
                  ": expected an unsigned 32-bit number, got \"" + it->second.value + "\"";
          return false;
        }
        *target = static_cast<std::uint32_t>(v);
      }
      continue;
    }
    if (name == "DUMMYUSAGE") {
      for (const auto& [key, kv] : s.keys) {
        std::int64_t v = 0;
        if (key.size() == 9 && key.starts_with("DUMMY") && is_hex(key.substr(5)) &&
            parse_integer(kv.value, v) && v == 1)
          sheet.dummies.push_back(
              static_cast<std::uint16_t>(std::stoul(key.substr(5), nullptr, 16)));
      }
      continue;
    }
    // [XXXX] an object, [XXXXsubY] one of its sub-objects; other sections are not objects.
    const bool object = name.size() == 4 && is_hex(name);
    const bool sub_object = name.size() > 7 && name.size() <= 9 && is_hex(name.substr(0, 4)) &&
                            name.substr(4, 3) == "SUB" && is_hex(name.substr(7));
    if (!object && !sub_object) continue;
    EdsObject o;
    o.index = static_cast<std::uint16_t>(std::stoul(name.substr(0, 4), nullptr, 16));
    std::int64_t object_type = 7;  // VAR when absent
    if (const auto it = s.keys.find("OBJECTTYPE"); it != s.keys.end()) {
      if (!parse_integer(it->second.value, object_type) || object_type < 0 || object_type > 9) {
        error = file + ":" + std::to_string(it->second.line) + ": [" + s.name +
                "] ObjectType: expected 0x7 (VAR), 0x8 (ARRAY), 0x9 (RECORD) or another CiA 306 "
                "object code, got \"" +
                it->second.value + "\"";
        return false;
      }
    }
    if (sub_object) {
      o.subindex = static_cast<std::uint8_t>(std::stoul(name.substr(7), nullptr, 16));
      if (!read_object_keys(s, file, o, error, true)) return false;
      sheet.objects.push_back(o);
      continue;
    }
    if (object_type != 8 && object_type != 9) {  // a VAR (or DOMAIN): itself sub 0
      if (!read_object_keys(s, file, o, error, object_type == 7)) return false;
      sheet.objects.push_back(o);
      continue;
    }
    // ARRAY / RECORD: sub-objects in their own sections, or CompactSubObj=N (subs 1 … N like
    // the object, sub 0 their count).
    if (const auto it = s.keys.find("COMPACTSUBOBJ"); it != s.keys.end()) {
      std::int64_t n = 0;
      if (!parse_integer(it->second.value, n) || n < 0 || n > 254) {
        error = file + ":" + std::to_string(it->second.line) + ": [" + s.name +
                "] CompactSubObj: expected 0 … 254, got \"" + it->second.value + "\"";
        return false;
      }
      if (n > 0) {
        EdsObject element = o;
        if (!read_object_keys(s, file, element, error, true)) return false;
        EdsObject count = o;
        count.name = element.name + " (number of entries)";
        count.data_type = 0x0005;
        count.access = EdsAccess::kReadOnly;
        count.line = s.line;
        sheet.objects.push_back(count);
        for (std::int64_t k = 1; k <= n; ++k) {
          element.subindex = static_cast<std::uint8_t>(k);
          sheet.objects.push_back(element);
        }
      }
    }
  }
  out = std::move(sheet);
  return true;
}

bool load_electronic_data_sheet(const std::string& path, ElectronicDataSheet& out,
                                std::string& error) {
  std::ifstream in(path);
  if (!in) {
    error = path + ": cannot be read";
    return false;
  }
  return parse_electronic_data_sheet(in, path, out, error);
}

std::vector<std::string> check_against_data_sheet(const CanSettings& s,
                                                  const ElectronicDataSheet& sheet) {
  std::vector<std::string> findings;
  const auto at = [&](const EdsObject& o) { return sheet.file + ":" + std::to_string(o.line); };

  // Identity: what the data sheet describes against what can.identity expects.
  const auto identity = [&](const char* key, const std::optional<std::uint32_t>& expected,
                            const std::optional<std::uint32_t>& described) {
    if (expected && described && *expected != *described)
      findings.push_back(std::string("can.identity.") + key + ": expects " + hex(*expected, 8) +
                         ", " + sheet.file + " [DeviceInfo] describes " + hex(*described, 8));
  };
  identity("vendor_id", s.identity.vendor_id, sheet.vendor_number);
  identity("product_code", s.identity.product_code, sheet.product_number);
  identity("revision", s.identity.revision, sheet.revision_number);

  enum Use : unsigned { kRead = 1, kWrite = 2, kTpdo = 4, kRpdo = 8 };
  // `size` 0: any size an expedited SDO carries (1 … 4 bytes).
  const auto need = [&](std::uint16_t index, std::uint8_t sub, std::size_t size,
                        std::optional<bool> is_signed, unsigned use, const std::string& what) {
    const EdsObject* o = sheet.find(index, sub);
    const std::string name = object_text(index, sub) + " (" + what + ")";
    if (o == nullptr) {
      findings.push_back(name + ": not in " + sheet.file);
      return o;
    }
    const std::string says = at(*o) + " says ";
    const std::size_t bytes = eds_type_bytes(o->data_type);
    if (size != 0 && bytes != size)
      findings.push_back(name + ": expected " + std::to_string(size) + " byte" +
                         (size == 1 ? "" : "s") + ", " + says + eds_type_name(o->data_type));
    else if (size == 0 && (bytes == 0 || bytes > 4))
      findings.push_back(name + ": expected an object of 1 to 4 bytes, " + says +
                         eds_type_name(o->data_type));
    else if (is_signed && eds_type_signed(o->data_type) != *is_signed)
      findings.push_back(name + ": expected " + (*is_signed ? "a signed" : "an unsigned") +
                         " object, " + says + eds_type_name(o->data_type));
    if ((use & (kRead | kTpdo)) != 0 && !readable(o->access))
      findings.push_back(name + ": expected a readable object, " + says +
                         "AccessType=" + access_name(o->access));
    if ((use & (kWrite | kRpdo)) != 0 && !writable(o->access))
      findings.push_back(name + ": expected a writable object, " + says +
                         "AccessType=" + access_name(o->access));
    if ((use & (kTpdo | kRpdo)) != 0 && !o->pdo_mapping)
      findings.push_back(name + ": expected a PDO-mappable object, " + says + "PDOMapping=0");
    return o;
  };

  // The PDOs can.yaml configures: their fields, and the objects the start-up writes for them.
  struct Pdo {
    const PdoLayout* layout;
    const char* key;
    std::uint16_t communication;
    std::uint16_t mapping;
    bool tpdo;
  };
  const Pdo pdos[] = {
      {&s.tpdo1, "can.tpdo1", canopen::od::kTpdoCommunication, canopen::od::kTpdoMapping, true},
      {&s.tpdo2, "can.tpdo2", canopen::od::kTpdoCommunication + 1, canopen::od::kTpdoMapping + 1,
       true},
      {&s.rpdo1, "can.rpdo1", canopen::od::kRpdoCommunication, canopen::od::kRpdoMapping, false},
  };
  for (const Pdo& p : pdos) {
    const std::string key = p.key;
    need(p.communication, 1, 4, std::nullopt, kRead | kWrite, key + " COB-ID");
    need(p.communication, 2, 1, std::nullopt, kRead | kWrite, key + " transmission type");
    if (p.tpdo && p.layout->inhibit_time_100us)
      need(p.communication, 3, 2, std::nullopt, kRead | kWrite, key + ".inhibit_time_100us");
    if (p.layout->event_timer_ms)
      need(p.communication, 5, 2, std::nullopt, kRead | kWrite, key + ".event_timer_ms");
    need(p.mapping, 0, 1, std::nullopt, kRead | kWrite, key + " number of mapped objects");
    for (std::size_t i = 0; i < p.layout->fields.size(); ++i) {
      const PdoField& f = p.layout->fields[i];
      const std::string field = key + ".fields[" + std::to_string(i) + "]";
      need(p.mapping, static_cast<std::uint8_t>(i + 1), 4, std::nullopt, kRead | kWrite,
           key + " mapping entry " + std::to_string(i + 1));
      if (f.signal == PdoSignal::kPadding && f.index == 0) {
        const std::uint16_t dummy =
            f.size_bytes == 1 ? 0x0005 : (f.size_bytes == 2 ? 0x0006 : 0x0007);
        if (std::find(sheet.dummies.begin(), sheet.dummies.end(), dummy) == sheet.dummies.end())
          findings.push_back(field + " (padding of " + std::to_string(f.size_bytes) +
                             " bytes): expected [DummyUsage] Dummy" + hex(dummy, 4).substr(2) +
                             "=1 in " + sheet.file);
        continue;
      }
      need(f.index, f.subindex, f.size_bytes, f.is_signed, p.tpdo ? kTpdo : kRpdo, field);
    }
  }

  // The objects of the start-up besides the PDOs.
  need(canopen::od::kProducerHeartbeatTime, 0, 2, std::nullopt, kRead | kWrite,
       "can.heartbeat_producer_ms");
  need(canopen::od::kConsumerHeartbeatTime, 1, 4, std::nullopt, kRead | kWrite,
       "can.heartbeat_consumer_ms");
  need(canopen::od::kModesOfOperation, 0, 1, std::nullopt, kRead | kWrite, "can.operation_mode");
  need(canopen::od::kModesOfOperationDisplay, 0, 1, std::nullopt, kRead,
       "mode of operation display");
  need(canopen::od::kMotorRatedTorque, 0, 4, std::nullopt, kRead, "motor rated torque");
  for (std::uint8_t sub = 1; sub <= 4; ++sub)
    need(canopen::od::kIdentity, sub, 4, std::nullopt, kRead, "identity");

  const auto written = [&](const DriveObjectAddress& a, std::uint32_t value,
                           const std::string& what) {
    const EdsObject* o = need(a.index, a.subindex, a.size, std::nullopt, kRead | kWrite, what);
    if (o == nullptr) return;
    // The value as the object's type reads it (two's complement for signed types).
    std::int64_t v = value;
    if (eds_type_signed(o->data_type) && a.size < 8) {
      const std::int64_t span = std::int64_t{1} << (8 * a.size);
      if (v >= span / 2) v -= span;
    }
    const bool low = o->low_limit && v < as_typed(*o->low_limit, o->data_type);
    const bool high = o->high_limit && v > as_typed(*o->high_limit, o->data_type);
    if (low || high)
      findings.push_back(object_text(a.index, a.subindex) + " (" + what + "): value " +
                         std::to_string(v) + " outside " + at(*o) + "'s LowLimit … HighLimit " +
                         (o->low_limit ? std::to_string(as_typed(*o->low_limit, o->data_type))
                                       : std::string("–")) +
                         " … " +
                         (o->high_limit ? std::to_string(as_typed(*o->high_limit, o->data_type))
                                        : std::string("–")));
  };
  if (s.drive_rpdo_timeout_object)
    written(*s.drive_rpdo_timeout_object, s.drive_rpdo_timeout_ms, "can.drive_rpdo_timeout_object");
  for (std::size_t i = 0; i < s.drive_objects.size(); ++i)
    written(s.drive_objects[i].object, s.drive_objects[i].value,
            "can.drive_objects[" + std::to_string(i) + "]");
  return findings;
}

}  // namespace cablecue::drivers
