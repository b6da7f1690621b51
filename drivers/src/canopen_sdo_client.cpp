// The master's SDO client: expedited and segmented transfers, one at a time, each waited for
// within can.sdo_timeout_ms and tried again up to can.sdo_retries times.
#include "cablecue/drivers/canopen_master.hpp"

#include <algorithm>

namespace cablecue::drivers {

using canopen::SdoCommand;
using canopen::SdoMessage;

namespace {
constexpr std::int64_t kMs = 1'000'000;

// The drive aborted the transfer: counted, and its code handed out where asked for.
SdoStatus aborted(MasterStatistics& stats, std::uint32_t code, std::uint32_t* abort_code) {
  ++stats.sdo_aborts;
  if (abort_code) *abort_code = code;
  return SdoStatus::kAborted;
}
}  // namespace

const char* to_string(SdoStatus status) {
  switch (status) {
    case SdoStatus::kOk:
      return "ok";
    case SdoStatus::kTimeout:
      return "timeout";
    case SdoStatus::kAborted:
      return "aborted";
    case SdoStatus::kBusError:
      return "bus error";
    case SdoStatus::kUnexpected:
      return "unexpected response";
  }
  return "?";
}

SdoStatus CanopenMaster::sdo_transfer(std::uint8_t node, const SdoMessage& request,
                                      SdoMessage& response, std::uint32_t* abort_code) {
  const int index = index_of(node);
  if (index < 0) return SdoStatus::kUnexpected;
  sdo_pending_index_ = request.index;
  sdo_pending_sub_ = request.subindex;
  const CanFrame frame = canopen::make_sdo(settings_.sdo_request_cob_id_base + node, request);
  for (std::uint32_t attempt = 0; attempt <= settings_.sdo_retries; ++attempt) {
    const SdoStatus e = sdo_exchange(index, frame);
    if (e == SdoStatus::kTimeout) continue;
    if (e != SdoStatus::kOk) return e;
    response = sdo_answer_;
    if (response.command == SdoCommand::kAbort)
      return aborted(stats_, response.value, abort_code);
    if (response.index != request.index || response.subindex != request.subindex)
      return SdoStatus::kUnexpected;
    return SdoStatus::kOk;
  }
  return SdoStatus::kTimeout;
}

SdoStatus CanopenMaster::sdo_exchange(int index, const CanFrame& request) {
  sdo_node_index_ = index;
  sdo_answered_ = false;
  if (bus_.send(request) != SendResult::kSent) {
    sdo_node_index_ = -1;
    return SdoStatus::kBusError;
  }
  const std::int64_t deadline =
      bus_.now_ns() + static_cast<std::int64_t>(settings_.sdo_timeout_ms) * kMs;
  while (!sdo_answered_ && bus_.now_ns() < deadline) drain(deadline, false);
  sdo_node_index_ = -1;
  if (!sdo_answered_) {
    ++stats_.sdo_timeouts;
    return SdoStatus::kTimeout;
  }
  return SdoStatus::kOk;
}

SdoStatus CanopenMaster::sdo_read_string(std::uint8_t node, std::uint16_t index,
                                         std::uint8_t subindex, std::string& value,
                                         std::uint32_t* abort_code) {
  const int i = index_of(node);
  if (i < 0) return SdoStatus::kUnexpected;
  SdoMessage req{SdoCommand::kUploadRequest, index, subindex, 0, 0};
  SdoMessage resp;
  const SdoStatus s = sdo_transfer(node, req, resp, abort_code);
  if (s != SdoStatus::kOk) return s;
  value.clear();
  if (resp.command == SdoCommand::kUploadResponse) {
    const std::size_t n = resp.size != 0 ? resp.size : 4;
    for (std::size_t k = 0; k < n; ++k) {
      const char c = static_cast<char>((resp.value >> (8 * k)) & 0xFF);
      if (resp.size == 0 && c == '\0') break;
      value.push_back(c);
    }
    return SdoStatus::kOk;
  }
  if (resp.command != SdoCommand::kUploadSegmented) return SdoStatus::kUnexpected;
  const std::uint32_t request_id = settings_.sdo_request_cob_id_base + node;
  const auto abort_transfer = [&](std::uint32_t code) { send_sdo_abort(node, index, subindex, code); };
  const std::size_t size = resp.value;
  bool toggle = false;
  // At most size / 7 + 1 segments; a server sending more is cut off.
  for (std::size_t segments = 0; segments <= size / 7 + 1; ++segments) {
    const SdoStatus e =
        sdo_exchange(i, canopen::make_sdo_upload_segment_request(request_id, toggle));
    if (e == SdoStatus::kTimeout) abort_transfer(canopen::sdo_abort::kTimeout);
    if (e != SdoStatus::kOk) return e;
    if (sdo_answer_.command == SdoCommand::kAbort)
      return aborted(stats_, sdo_answer_.value, abort_code);
    bool t = false;
    bool last = false;
    std::size_t n = 0;
    std::array<std::uint8_t, 7> data{};
    if (!canopen::decode_sdo_segment(sdo_answer_frame_, t, data, n, last)) {
      abort_transfer(canopen::sdo_abort::kUnknownCommand);
      return SdoStatus::kUnexpected;
    }
    if (t != toggle) {
      abort_transfer(canopen::sdo_abort::kToggleBit);
      return SdoStatus::kUnexpected;
    }
    value.append(reinterpret_cast<const char*>(data.data()), n);
    toggle = !toggle;
    if (last) return value.size() == size || size == 0 ? SdoStatus::kOk : SdoStatus::kUnexpected;
  }
  abort_transfer(canopen::sdo_abort::kGeneral);
  return SdoStatus::kUnexpected;
}

bool CanopenMaster::begin_object_access(const ObjectAccess& a) {
  if (access_active_) return false;
  const int i = index_of(a.node);
  if (i < 0) return false;
  access_ = a;
  access_result_ = ObjectAccessResult{};
  access_node_index_ = i;
  access_attempt_ = 0;
  access_segmented_ = false;
  access_toggle_ = false;
  access_text_expected_ = 0;
  access_active_ = true;
  access_ended_ = false;
  const SdoMessage request =
      a.write ? SdoMessage{SdoCommand::kDownloadRequest, a.index, a.subindex, a.size, a.value}
              : SdoMessage{SdoCommand::kUploadRequest, a.index, a.subindex, 0, 0};
  send_access_request(canopen::make_sdo(settings_.sdo_request_cob_id_base + a.node, request));
  return true;
}

void CanopenMaster::send_access_request(const CanFrame& request) {
  sdo_node_index_ = access_node_index_;
  sdo_pending_index_ = access_.index;
  sdo_pending_sub_ = access_.subindex;
  sdo_answered_ = false;
  access_frame_ = request;
  access_deadline_ns_ =
      bus_.now_ns() + static_cast<std::int64_t>(settings_.sdo_timeout_ms) * kMs;
  if (bus_.send(request) != SendResult::kSent) end_object_access(SdoStatus::kBusError);
}

void CanopenMaster::end_object_access(SdoStatus status) {
  access_result_.status = status;
  access_active_ = false;
  access_ended_ = true;
  sdo_node_index_ = -1;
}

bool CanopenMaster::service_object_access() {
  if (access_ended_) {
    access_ended_ = false;
    return true;
  }
  if (!access_active_) return false;
  const auto ended = [this](SdoStatus status) {
    end_object_access(status);
    access_ended_ = false;
    return true;
  };
  if (!sdo_answered_) {
    if (bus_.now_ns() < access_deadline_ns_) return false;
    ++stats_.sdo_timeouts;
    if (!access_segmented_ && access_attempt_ < settings_.sdo_retries) {
      ++access_attempt_;
      send_access_request(access_frame_);
      return access_ended_ ? ended(access_result_.status) : false;
    }
    if (access_segmented_)
      send_sdo_abort(access_.node, access_.index, access_.subindex, canopen::sdo_abort::kTimeout);
    return ended(SdoStatus::kTimeout);
  }
  const SdoMessage& m = sdo_answer_;
  if (m.command == SdoCommand::kAbort)
    return ended(aborted(stats_, m.value, &access_result_.abort_code));
  if (access_segmented_) {
    bool toggle = false;
    bool last = false;
    std::size_t n = 0;
    std::array<std::uint8_t, 7> data{};
    std::uint32_t abort = 0;
    if (!canopen::decode_sdo_segment(sdo_answer_frame_, toggle, data, n, last))
      abort = canopen::sdo_abort::kUnknownCommand;
    else if (toggle != access_toggle_)
      abort = canopen::sdo_abort::kToggleBit;
    else if (access_result_.text_size + n > kObjectTextMax)
      abort = canopen::sdo_abort::kGeneral;  // longer than the reply carries
    if (abort != 0) {
      send_sdo_abort(access_.node, access_.index, access_.subindex, abort);
      return ended(SdoStatus::kUnexpected);
    }
    for (std::size_t k = 0; k < n; ++k)
      access_result_.text[access_result_.text_size + k] = static_cast<char>(data[k]);
    access_result_.text_size = static_cast<std::uint8_t>(access_result_.text_size + n);
    if (last)
      return ended(access_text_expected_ == 0 || access_result_.text_size == access_text_expected_
                       ? SdoStatus::kOk
                       : SdoStatus::kUnexpected);
    access_toggle_ = !access_toggle_;
    send_access_request(canopen::make_sdo_upload_segment_request(
        settings_.sdo_request_cob_id_base + access_.node, access_toggle_));
    return access_ended_ ? ended(access_result_.status) : false;
  }
  if (access_.write)
    return ended(m.command == SdoCommand::kDownloadResponse ? SdoStatus::kOk
                                                            : SdoStatus::kUnexpected);
  if (m.command == SdoCommand::kUploadResponse) {
    access_result_.value = m.value;
    access_result_.size = m.size;
    if (access_.text) {  // up to 4 characters, or up to a NUL where the size is not indicated
      const std::size_t n = m.size != 0 ? m.size : 4;
      for (std::size_t k = 0; k < n; ++k) {
        const char c = static_cast<char>((m.value >> (8 * k)) & 0xFF);
        if (m.size == 0 && c == '\0') break;
        access_result_.text[access_result_.text_size++] = c;
      }
    }
    return ended(SdoStatus::kOk);
  }
  if (m.command == SdoCommand::kUploadSegmented && access_.text) {
    access_segmented_ = true;
    access_toggle_ = false;
    access_text_expected_ = m.value;
    send_access_request(canopen::make_sdo_upload_segment_request(
        settings_.sdo_request_cob_id_base + access_.node, false));
    return access_ended_ ? ended(access_result_.status) : false;
  }
  if (m.command == SdoCommand::kUploadSegmented)  // a string asked for as a number
    send_sdo_abort(access_.node, access_.index, access_.subindex,
                   canopen::sdo_abort::kUnknownCommand);
  return ended(SdoStatus::kUnexpected);
}

void CanopenMaster::send_sdo_abort(std::uint8_t node, std::uint16_t index, std::uint8_t subindex,
                                   std::uint32_t code) {
  (void)bus_.send(canopen::make_sdo(settings_.sdo_request_cob_id_base + node,
                                    SdoMessage{SdoCommand::kAbort, index, subindex, 0, code}));
}

SdoStatus CanopenMaster::sdo_write_bytes(std::uint8_t node, std::uint16_t index,
                                         std::uint8_t subindex, std::span<const std::uint8_t> data,
                                         std::uint32_t* abort_code) {
  if (data.size() <= 4) {
    std::uint32_t value = 0;
    for (std::size_t k = 0; k < data.size(); ++k) value |= std::uint32_t{data[k]} << (8 * k);
    return sdo_write(node, index, subindex, value, static_cast<std::uint8_t>(data.size()),
                     abort_code);
  }
  const int i = index_of(node);
  if (i < 0) return SdoStatus::kUnexpected;
  const std::uint32_t request_id = settings_.sdo_request_cob_id_base + node;
  sdo_pending_index_ = index;
  sdo_pending_sub_ = subindex;
  SdoStatus e = SdoStatus::kTimeout;
  const CanFrame initiate = canopen::make_sdo_download_initiate(
      request_id, index, subindex, static_cast<std::uint32_t>(data.size()));
  for (std::uint32_t attempt = 0; attempt <= settings_.sdo_retries && e == SdoStatus::kTimeout;
       ++attempt)
    e = sdo_exchange(i, initiate);
  if (e != SdoStatus::kOk) return e;
  if (sdo_answer_.command == SdoCommand::kAbort) return aborted(stats_, sdo_answer_.value, abort_code);
  if (sdo_answer_.command != SdoCommand::kDownloadResponse) {
    send_sdo_abort(node, index, subindex, canopen::sdo_abort::kUnknownCommand);
    return SdoStatus::kUnexpected;
  }
  bool toggle = false;
  for (std::size_t offset = 0; offset < data.size();) {
    const std::size_t n = std::min<std::size_t>(7, data.size() - offset);
    const bool last = offset + n == data.size();
    e = sdo_exchange(i, canopen::make_sdo_segment(request_id, toggle, data.data() + offset, n, last));
    if (e == SdoStatus::kTimeout) send_sdo_abort(node, index, subindex, canopen::sdo_abort::kTimeout);
    if (e != SdoStatus::kOk) return e;
    if (sdo_answer_.command == SdoCommand::kAbort) return aborted(stats_, sdo_answer_.value, abort_code);
    bool t = false;
    if (!canopen::decode_sdo_download_segment_response(sdo_answer_frame_, t)) {
      send_sdo_abort(node, index, subindex, canopen::sdo_abort::kUnknownCommand);
      return SdoStatus::kUnexpected;
    }
    if (t != toggle) {
      send_sdo_abort(node, index, subindex, canopen::sdo_abort::kToggleBit);
      return SdoStatus::kUnexpected;
    }
    toggle = !toggle;
    offset += n;
  }
  return SdoStatus::kOk;
}

SdoStatus CanopenMaster::sdo_write(std::uint8_t node, std::uint16_t index, std::uint8_t subindex,
                                   std::uint32_t value, std::uint8_t size,
                                   std::uint32_t* abort_code) {
  SdoMessage req{SdoCommand::kDownloadRequest, index, subindex, size, value};
  SdoMessage resp;
  const SdoStatus s = sdo_transfer(node, req, resp, abort_code);
  if (s == SdoStatus::kOk && resp.command != SdoCommand::kDownloadResponse)
    return SdoStatus::kUnexpected;
  return s;
}

SdoStatus CanopenMaster::sdo_read(std::uint8_t node, std::uint16_t index, std::uint8_t subindex,
                                  std::uint32_t& value, std::uint32_t* abort_code) {
  SdoMessage req{SdoCommand::kUploadRequest, index, subindex, 0, 0};
  SdoMessage resp;
  const SdoStatus s = sdo_transfer(node, req, resp, abort_code);
  if (s != SdoStatus::kOk) return s;
  if (resp.command != SdoCommand::kUploadResponse) return SdoStatus::kUnexpected;
  value = resp.value;
  return SdoStatus::kOk;
}

}  // namespace cablecue::drivers
