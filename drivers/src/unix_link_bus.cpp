#include "cablecue/drivers/unix_link_bus.hpp"

#include <linux/can.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "cablecue/platform/clock.hpp"
#include "linux_can_frame.hpp"

namespace cablecue::drivers {

namespace {

bool make_address(const std::string& path, sockaddr_un& addr) {
  if (path.empty() || path.size() >= sizeof addr.sun_path) return false;
  std::memset(&addr, 0, sizeof addr);
  addr.sun_family = AF_UNIX;
  std::memcpy(addr.sun_path, path.c_str(), path.size());
  return true;
}

timespec remaining(std::int64_t deadline_ns) {
  const std::int64_t wait = deadline_ns - monotonic_ns();
  return platform::to_timespec(wait > 0 ? wait : 0);
}

SendResult send_record(int fd, const can_frame& cf) {
  if (::send(fd, &cf, sizeof cf, MSG_DONTWAIT | MSG_NOSIGNAL) == static_cast<ssize_t>(sizeof cf))
    return SendResult::kSent;
  return (errno == EAGAIN || errno == ENOBUFS) ? SendResult::kQueueFull : SendResult::kBusDown;
}

}  // namespace

// --- client ---

UnixLinkBus::~UnixLinkBus() {
  close();
}

void UnixLinkBus::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  state_ = BusState::kDown;
}

OpenStatus UnixLinkBus::open(const std::string& path, std::uint32_t down_after) {
  close();
  sockaddr_un addr;
  if (!make_address(path, addr) || down_after == 0) return OpenStatus::kInvalidArgument;
  path_ = path;
  down_after_ = down_after;
  const int fd = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) return OpenStatus::kSystemError;
  if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    const int err = errno;
    ::close(fd);
    return (err == ENOENT || err == ECONNREFUSED) ? OpenStatus::kNoSuchInterface
                                                  : OpenStatus::kSystemError;
  }
  fd_ = fd;
  state_ = BusState::kActive;
  return OpenStatus::kOk;
}

SendResult UnixLinkBus::send(const CanFrame& frame) {
  SendResult result = SendResult::kBusDown;
  can_frame cf;
  if (!detail::to_linux(frame, cf))
    result = SendResult::kInvalidFrame;
  else if (fd_ >= 0)
    result = send_record(fd_, cf);
  account_send(stats_, state_, result, down_after_);
  return result;
}

std::size_t UnixLinkBus::receive(std::int64_t deadline_ns, std::span<CanFrame> out) {
  if (fd_ < 0) return 0;
  pollfd pfd{fd_, POLLIN, 0};
  const timespec timeout = remaining(deadline_ns);
  if (ppoll(&pfd, 1, &timeout, nullptr) <= 0) return 0;
  std::size_t n = 0;
  while (n < out.size()) {
    can_frame cf;
    const ssize_t got = recv(fd_, &cf, sizeof cf, MSG_DONTWAIT);
    if (got == 0 || (got < 0 && errno != EAGAIN && errno != EINTR)) {
      // The hub hung up.
      if (state_ != BusState::kDown) ++stats_.bus_down;
      state_ = BusState::kDown;
      ::close(fd_);
      fd_ = -1;
      break;
    }
    if (got < 0) break;
    if (got != static_cast<ssize_t>(sizeof cf)) continue;
    out[n] = detail::from_linux(cf);
    out[n].timestamp_ns = monotonic_ns();
    ++n;
    ++stats_.rx_frames;
  }
  return n;
}

// --- hub ---

UnixLinkHub::~UnixLinkHub() {
  close();
}

void UnixLinkHub::close() {
  for (std::size_t i = 0; i < kMaxClients; ++i) drop_client(i);
  if (listen_fd_ >= 0) {
    ::close(listen_fd_);
    ::unlink(path_.c_str());
  }
  listen_fd_ = -1;
  state_ = BusState::kDown;
}

OpenStatus UnixLinkHub::open(const std::string& path) {
  close();
  client_fds_.fill(-1);
  sockaddr_un addr;
  if (!make_address(path, addr)) return OpenStatus::kInvalidArgument;
  const int fd = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) return OpenStatus::kSystemError;
  ::unlink(path.c_str());
  if (bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 ||
      listen(fd, static_cast<int>(kMaxClients)) != 0) {
    ::close(fd);
    return OpenStatus::kSystemError;
  }
  listen_fd_ = fd;
  path_ = path;
  state_ = BusState::kActive;
  return OpenStatus::kOk;
}

std::size_t UnixLinkHub::clients() const {
  std::size_t n = 0;
  for (int fd : client_fds_) n += fd >= 0 ? 1 : 0;
  return n;
}

void UnixLinkHub::drop_client(std::size_t i) {
  if (client_fds_[i] >= 0) ::close(client_fds_[i]);
  client_fds_[i] = -1;
}

void UnixLinkHub::accept_clients() {
  for (;;) {
    const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;
    std::size_t slot = kMaxClients;
    for (std::size_t i = 0; i < kMaxClients && slot == kMaxClients; ++i)
      if (client_fds_[i] < 0) slot = i;
    if (slot == kMaxClients) {
      ::close(fd);  // full
      continue;
    }
    client_fds_[slot] = fd;
  }
}

void UnixLinkHub::forward(std::size_t from, const void* record) {
  for (std::size_t i = 0; i < kMaxClients; ++i) {
    if (i == from || client_fds_[i] < 0) continue;
    if (send_record(client_fds_[i], *static_cast<const can_frame*>(record)) == SendResult::kSent)
      continue;
    if (errno == EAGAIN || errno == ENOBUFS)
      ++stats_.tx_queue_full;
    else
      drop_client(i);
  }
}

SendResult UnixLinkHub::send(const CanFrame& frame) {
  can_frame cf;
  SendResult result = SendResult::kSent;
  if (listen_fd_ < 0)
    result = SendResult::kBusDown;
  else if (!detail::to_linux(frame, cf))
    result = SendResult::kInvalidFrame;
  else
    forward(kMaxClients, &cf);  // a frame with nobody listening is still "on the bus"
  account_send(stats_, state_, result, 20);
  return result;
}

std::size_t UnixLinkHub::receive(std::int64_t deadline_ns, std::span<CanFrame> out) {
  if (listen_fd_ < 0) return 0;
  std::array<pollfd, kMaxClients + 1> pfds{};
  std::array<std::size_t, kMaxClients + 1> slot{};
  std::size_t n = 0;
  do {
    nfds_t count = 0;
    pfds[count++] = pollfd{listen_fd_, POLLIN, 0};
    for (std::size_t i = 0; i < kMaxClients; ++i) {
      if (client_fds_[i] < 0) continue;
      slot[count] = i;
      pfds[count++] = pollfd{client_fds_[i], POLLIN, 0};
    }
    const timespec timeout = remaining(deadline_ns);
    if (ppoll(pfds.data(), count, &timeout, nullptr) <= 0) return n;
    if (pfds[0].revents & POLLIN) accept_clients();
    for (nfds_t p = 1; p < count; ++p) {
      if (pfds[p].revents == 0) continue;
      const std::size_t i = slot[p];
      while (n < out.size() && client_fds_[i] >= 0) {
        can_frame cf;
        const ssize_t got = recv(client_fds_[i], &cf, sizeof cf, MSG_DONTWAIT);
        if (got == 0 || (got < 0 && errno != EAGAIN && errno != EINTR)) {
          drop_client(i);
          break;
        }
        if (got < 0) break;
        if (got != static_cast<ssize_t>(sizeof cf)) continue;
        forward(i, &cf);
        out[n] = detail::from_linux(cf);
        out[n].timestamp_ns = monotonic_ns();
        ++n;
        ++stats_.rx_frames;
      }
    }
    // Only a new connection woke us: keep waiting for frames.
  } while (n == 0 && monotonic_ns() < deadline_ns);
  return n;
}

}  // namespace cablecue::drivers
