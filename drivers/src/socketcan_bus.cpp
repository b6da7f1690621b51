#include "cablecue/drivers/socketcan_bus.hpp"

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>

#include "cablecue/platform/clock.hpp"
#include "linux_can_frame.hpp"

namespace cablecue::drivers {

const char* to_string(OpenStatus status) {
  switch (status) {
    case OpenStatus::kOk:
      return "ok";
    case OpenStatus::kNoSuchInterface:
      return "no such interface";
    case OpenStatus::kNotSupported:
      return "CAN not supported by the kernel";
    case OpenStatus::kSystemError:
      return "system error";
    case OpenStatus::kInvalidArgument:
      return "invalid argument";
  }
  return "?";
}

namespace {

using platform::realtime_ns;
using platform::to_timespec;

}  // namespace

SocketCanBus::~SocketCanBus() {
  close();
}

void SocketCanBus::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  state_ = BusState::kDown;
}

OpenStatus SocketCanBus::open(const std::string& interface, std::span<const std::uint32_t> ids,
                              std::uint32_t down_after) {
  close();
  if (interface.empty() || interface.size() >= IFNAMSIZ || ids.size() > kMaxFilters ||
      down_after == 0)
    return OpenStatus::kInvalidArgument;
  down_after_ = down_after;
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    os_error_ = errno;
    return (errno == EAFNOSUPPORT || errno == EPROTONOSUPPORT || errno == EACCES || errno == EPERM)
               ? OpenStatus::kNotSupported
               : OpenStatus::kSystemError;
  }
  const auto fail = [&](OpenStatus s) {
    os_error_ = errno;
    ::close(fd);
    return s;
  };
  const unsigned ifindex = if_nametoindex(interface.c_str());
  if (ifindex == 0) return fail(OpenStatus::kNoSuchInterface);

  std::array<can_filter, kMaxFilters> filters{};
  for (std::size_t i = 0; i < ids.size(); ++i) {
    filters[i].can_id = ids[i] & CAN_SFF_MASK;
    filters[i].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
  }
  if (!ids.empty() && setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
                                 static_cast<socklen_t>(ids.size() * sizeof(can_filter))) != 0)
    return fail(OpenStatus::kSystemError);
  const can_err_mask_t err_mask = CAN_ERR_TX_TIMEOUT | CAN_ERR_LOSTARB | CAN_ERR_CRTL |
                                  CAN_ERR_PROT | CAN_ERR_TRX | CAN_ERR_ACK | CAN_ERR_BUSOFF |
                                  CAN_ERR_BUSERROR | CAN_ERR_RESTARTED;
  if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) != 0)
    return fail(OpenStatus::kSystemError);
  const int one = 1;
  // Timestamps and the drop counter are best effort: not every kernel offers them.
  (void)setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one);
  (void)setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one);

  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(ifindex);
  if (bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0)
    return fail(OpenStatus::kSystemError);
  fd_ = fd;
  os_error_ = 0;
  last_drop_count_ = 0;
  stats_ = BusStatistics{};
  state_ = BusState::kActive;
  return OpenStatus::kOk;
}

OpenStatus SocketCanBus::adopt(int fd, std::uint32_t down_after) {
  close();
  if (fd < 0 || down_after == 0) return OpenStatus::kInvalidArgument;
  fd_ = fd;
  down_after_ = down_after;
  os_error_ = 0;
  last_drop_count_ = 0;
  stats_ = BusStatistics{};
  state_ = BusState::kActive;
  return OpenStatus::kOk;
}

SendResult SocketCanBus::send(const CanFrame& frame) {
  SendResult result = SendResult::kSent;
  can_frame cf;
  if (fd_ < 0) {
    result = SendResult::kBusDown;
  } else if (!detail::to_linux(frame, cf)) {
    result = SendResult::kInvalidFrame;
  } else if (::send(fd_, &cf, sizeof cf, MSG_DONTWAIT) != static_cast<ssize_t>(sizeof cf)) {
    result = (errno == ENOBUFS || errno == EAGAIN) ? SendResult::kQueueFull : SendResult::kBusDown;
  }
  account_send(stats_, state_, result, down_after_);
  return result;
}

std::size_t SocketCanBus::receive(std::int64_t deadline_ns, std::span<CanFrame> out) {
  if (fd_ < 0) return 0;
  pollfd pfd{fd_, POLLIN, 0};
  const std::int64_t wait = deadline_ns - monotonic_ns();
  const timespec timeout = to_timespec(wait > 0 ? wait : 0);
  if (ppoll(&pfd, 1, &timeout, nullptr) <= 0) return 0;

  std::size_t n = 0;
  std::int64_t mono_minus_real = 0;
  bool have_offset = false;
  while (n < out.size()) {  // the rest stays queued for the next call
    can_frame cf;
    iovec iov{&cf, sizeof cf};
    alignas(cmsghdr) std::array<char, CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(__u32))>
        control{};
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control.data();
    msg.msg_controllen = control.size();
    const ssize_t got = recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (got < 0) {
      if (errno == ENETDOWN || errno == ENODEV || errno == ENXIO) {
        if (state_ != BusState::kDown) ++stats_.bus_down;
        state_ = BusState::kDown;
      }
      break;  // EAGAIN: drained
    }
    if (got != static_cast<ssize_t>(sizeof cf)) continue;  // CAN FD frames are not enabled
    std::int64_t stamp = 0;
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level != SOL_SOCKET) continue;
      if (c->cmsg_type == SO_TIMESTAMPNS) {
        timespec ts;
        std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
        stamp = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
      } else if (c->cmsg_type == SO_RXQ_OVFL) {
        __u32 drops;
        std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
        stats_.rx_dropped += drops - last_drop_count_;
        last_drop_count_ = drops;
      }
    }
    if (cf.can_id & CAN_ERR_FLAG) {
      std::array<std::uint8_t, 8> data{};
      std::memcpy(data.data(), cf.data, 8);
      account_error(stats_, state_, decode_error_frame(cf.can_id & CAN_ERR_MASK, data));
      continue;
    }
    CanFrame& f = out[n++];
    f = detail::from_linux(cf);
    if (stamp != 0) {
      if (!have_offset) {
        mono_minus_real = monotonic_ns() - realtime_ns();
        have_offset = true;
      }
      f.timestamp_ns = stamp + mono_minus_real;
    } else {
      f.timestamp_ns = monotonic_ns();
    }
    ++stats_.rx_frames;
  }
  return n;
}

void SocketCanBus::flush_pending() {}

}  // namespace cablecue::drivers
