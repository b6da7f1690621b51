// The unix SEQPACKET link: hub forwarding between clients, hub endpoint, hang-up → bus down.
// The SocketCAN backend on a socket pair whose other end plays the kernel: the bus state follows
// its error frames.
#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>
#include <string>

#include "cablecue/drivers/unix_link_bus.hpp"

namespace cablecue::drivers {
namespace {

constexpr std::int64_t kMs = 1'000'000;

std::string socket_path() {
  return "/tmp/cablecue-test-link-" + std::to_string(getpid()) + ".sock";
}

CanFrame frame(std::uint32_t id, std::uint8_t len, std::uint8_t first) {
  CanFrame f;
  f.id = id;
  f.len = len;
  f.data[0] = first;
  return f;
}

// The hub forwards while its endpoint receives; clients wait through it.
std::size_t pump(UnixLinkHub& hub, std::span<CanFrame> out) {
  return hub.receive(monotonic_ns() + 20 * kMs, out);
}

TEST(UnixLink, HubForwardsBetweenClientsAndIsAnEndpoint) {
  const std::string path = socket_path();
  UnixLinkHub hub;
  ASSERT_EQ(hub.open(path), OpenStatus::kOk);
  UnixLinkBus a;
  UnixLinkBus b;
  ASSERT_EQ(a.open(path), OpenStatus::kOk);
  ASSERT_EQ(b.open(path), OpenStatus::kOk);
  std::array<CanFrame, 8> out;
  (void)hub.receive(monotonic_ns() + 10 * kMs, out);  // accepts both
  EXPECT_EQ(hub.clients(), 2u);

  ASSERT_EQ(a.send(frame(0x080, 0, 0)), SendResult::kSent);
  ASSERT_EQ(a.send(frame(0x201, 4, 7)), SendResult::kSent);
  std::size_t got = 0;
  for (int k = 0; k < 5 && got < 2; ++k) got += pump(hub, std::span(out).subspan(got));
  ASSERT_EQ(got, 2u);
  EXPECT_EQ(out[0].id, 0x080u);
  EXPECT_EQ(out[1].id, 0x201u);
  EXPECT_EQ(out[1].data[0], 7);
  ASSERT_EQ(b.receive(monotonic_ns() + 100 * kMs, out), 2u);  // forwarded to the other client
  EXPECT_EQ(out[1].len, 4);
  EXPECT_GT(out[0].timestamp_ns, 0);
  EXPECT_EQ(a.receive(monotonic_ns() + 5 * kMs, out), 0u);  // not echoed to the sender

  ASSERT_EQ(hub.send(frame(0x181, 8, 0x27)), SendResult::kSent);
  ASSERT_EQ(a.receive(monotonic_ns() + 100 * kMs, out), 1u);
  EXPECT_EQ(out[0].id, 0x181u);
  ASSERT_EQ(b.receive(monotonic_ns() + 100 * kMs, out), 1u);
  EXPECT_EQ(out[0].data[0], 0x27);

  CanFrame bad = frame(0x900, 2, 0);  // beyond 11 bits
  EXPECT_EQ(a.send(bad), SendResult::kInvalidFrame);

  hub.close();
  EXPECT_EQ(a.receive(monotonic_ns() + 100 * kMs, out), 0u);
  EXPECT_EQ(a.state(), BusState::kDown);
  EXPECT_EQ(a.send(frame(0x080, 0, 0)), SendResult::kBusDown);
  EXPECT_EQ(a.statistics().bus_down, 1u);
  EXPECT_NE(a.reconnect(), OpenStatus::kOk);
}

TEST(UnixLink, OpenFailsWithoutHub) {
  UnixLinkBus a;
  EXPECT_EQ(a.open("/tmp/cablecue-no-such-hub.sock"), OpenStatus::kNoSuchInterface);
  EXPECT_EQ(a.send(frame(0x080, 0, 0)), SendResult::kBusDown);
}

TEST(SocketCan, ReportsMissingInterfaceOrKernelSupport) {
  SocketCanBus bus;
  const OpenStatus s = bus.open("cablecue-none0", {});
  // Without AF_CAN in the kernel the socket fails; with it, the interface does not exist.
  EXPECT_TRUE(s == OpenStatus::kNotSupported || s == OpenStatus::kNoSuchInterface) << to_string(s);
  EXPECT_FALSE(bus.is_open());
  EXPECT_EQ(bus.send(frame(0x080, 0, 0)), SendResult::kBusDown);
}

/// A socket pair: `bus` has adopted one end, the test writes to the other what the kernel would.
struct KernelSide {
  KernelSide() {
    int sv[2];
    if (socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0, sv) != 0) return;
    kernel = sv[1];
    status = bus.adopt(sv[0]);
  }
  ~KernelSide() {
    if (kernel >= 0) ::close(kernel);
  }
  bool deliver(canid_t id, std::uint8_t data1 = 0) const {
    can_frame cf;
    std::memset(&cf, 0, sizeof cf);
    cf.can_id = id;
    cf.len = (id & CAN_ERR_FLAG) ? CAN_ERR_DLC : 1;
    cf.data[1] = data1;
    return ::send(kernel, &cf, sizeof cf, 0) == static_cast<ssize_t>(sizeof cf);
  }
  /// Frames the bus handed to the kernel since the last call.
  int sent() const {
    int n = 0;
    can_frame cf;
    while (recv(kernel, &cf, sizeof cf, MSG_DONTWAIT) == static_cast<ssize_t>(sizeof cf)) ++n;
    return n;
  }
  std::size_t receive(std::span<CanFrame> out) {
    return bus.receive(monotonic_ns() + 20 * kMs, out);
  }

  SocketCanBus bus;
  int kernel = -1;
  OpenStatus status = OpenStatus::kSystemError;
};

TEST(SocketCan, BusOffFollowsTheErrorFramesAndOnlyTheRestartReportEndsIt) {
  KernelSide k;
  ASSERT_EQ(k.status, OpenStatus::kOk);
  std::array<CanFrame, 8> out;
  ASSERT_TRUE(k.deliver(CAN_ERR_FLAG | CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE));
  EXPECT_EQ(k.receive(out), 0u);  // error frames are state, not data
  EXPECT_EQ(k.bus.state(), BusState::kErrorPassive);

  ASSERT_TRUE(k.deliver(CAN_ERR_FLAG | CAN_ERR_BUSOFF));
  EXPECT_EQ(k.receive(out), 0u);
  EXPECT_EQ(k.bus.state(), BusState::kBusOff);
  EXPECT_EQ(k.bus.statistics().bus_off, 1u);

  // The kernel accepts frames during bus-off (queued while the carrier is down).
  for (int i = 0; i < 25; ++i) EXPECT_EQ(k.bus.send(frame(0x080, 0, 0)), SendResult::kSent);
  EXPECT_EQ(k.sent(), 25);
  EXPECT_EQ(k.bus.state(), BusState::kBusOff);
  // Neither a level report nor a data frame ends it.
  ASSERT_TRUE(k.deliver(CAN_ERR_FLAG | CAN_ERR_CRTL, CAN_ERR_CRTL_ACTIVE));
  ASSERT_TRUE(k.deliver(0x181, 0x27));
  ASSERT_EQ(k.receive(out), 1u);
  EXPECT_EQ(out[0].id, 0x181u);
  EXPECT_EQ(k.bus.state(), BusState::kBusOff);
  EXPECT_EQ(k.bus.statistics().restarted, 0u);

  ASSERT_TRUE(k.deliver(CAN_ERR_FLAG | CAN_ERR_RESTARTED));
  EXPECT_EQ(k.receive(out), 0u);
  EXPECT_EQ(k.bus.state(), BusState::kActive);
  EXPECT_EQ(k.bus.statistics().restarted, 1u);
  EXPECT_EQ(k.bus.statistics().rx_error_frames, 4u);
}

TEST(SocketCan, AdoptRefusesNoSocket) {
  SocketCanBus bus;
  EXPECT_EQ(bus.adopt(-1), OpenStatus::kInvalidArgument);
  EXPECT_FALSE(bus.is_open());
}

}  // namespace
}  // namespace cablecue::drivers
