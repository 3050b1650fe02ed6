#include "qm/can/can_bus.hpp"

#include <cerrno>
#include <cstring>
#include <ctime>

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include "qm/common/clock.hpp"

namespace qm::can {
namespace {

int64_t realtime_ns() {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

std::string errno_text(int e) {
  return std::strerror(e);
}

bool is_down_errno(int e) {
  return e == ENETDOWN || e == ENODEV || e == ENXIO || e == ENETUNREACH;
}

class SocketCanBus final : public CanBus {
 public:
  SocketCanBus(const std::string& interface, std::vector<Filter> filters, bool error_frames)
      : CanBus(interface), filters_(std::move(filters)), error_frames_(error_frames) {
    std::string why;
    if (!open(&why)) throw CanError(why);
  }
  ~SocketCanBus() override { close(); }

  int fd() const override { return fd_; }

  IoStatus send(const Frame& f) override {
    if (fd_ < 0) {
      last_error_ = interface_ + ": closed";
      return IoStatus::kDown;
    }
    can_frame cf{};
    cf.can_id = f.id & (f.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
    if (f.extended) cf.can_id |= CAN_EFF_FLAG;
    if (f.rtr) cf.can_id |= CAN_RTR_FLAG;
    cf.can_dlc = f.len > 8 ? 8 : f.len;
    std::memcpy(cf.data, f.data.data(), 8);
    ssize_t n = ::write(fd_, &cf, sizeof cf);
    if (n == ssize_t(sizeof cf)) return IoStatus::kOk;
    int e = n < 0 ? errno : EIO;
    last_error_ = interface_ + ": send: " + errno_text(e);
    if (e == EAGAIN || e == ENOBUFS) return IoStatus::kEmpty;
    return is_down_errno(e) ? IoStatus::kDown : IoStatus::kError;
  }

  IoStatus receive(Frame& f) override {
    if (fd_ < 0) {
      last_error_ = interface_ + ": closed";
      return IoStatus::kDown;
    }
    can_frame cf{};
    iovec iov{&cf, sizeof cf};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec)) + 64];
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (n < 0) {
      int e = errno;
      if (e == EAGAIN || e == EWOULDBLOCK) return IoStatus::kEmpty;
      last_error_ = interface_ + ": receive: " + errno_text(e);
      return is_down_errno(e) ? IoStatus::kDown : IoStatus::kError;
    }
    if (n != ssize_t(sizeof cf)) {
      last_error_ = interface_ + ": short read of " + std::to_string(n) + " bytes";
      return IoStatus::kError;
    }
    f = Frame{};
    f.error = cf.can_id & CAN_ERR_FLAG;
    f.extended = cf.can_id & CAN_EFF_FLAG;
    f.rtr = cf.can_id & CAN_RTR_FLAG;
    f.id = f.error ? (cf.can_id & CAN_ERR_MASK) : f.extended ? (cf.can_id & CAN_EFF_MASK) : (cf.can_id & CAN_SFF_MASK);
    f.len = cf.can_dlc > 8 ? 8 : cf.can_dlc;
    std::memcpy(f.data.data(), cf.data, 8);
    f.timestamp_ns = 0;
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_TIMESTAMPNS) {
        timespec ts;
        std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
        f.timestamp_ns = int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
      }
    }
    if (f.timestamp_ns == 0) f.timestamp_ns = realtime_ns();
    return IoStatus::kOk;
  }

  bool reopen() override {
    close();
    std::string why;
    if (!open(&why)) {
      last_error_ = why;
      return false;
    }
    return true;
  }

 private:
  bool open(std::string* why) {
    int s = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (s < 0) {
      *why = interface_ + ": socket(PF_CAN, SOCK_RAW, CAN_RAW): " + errno_text(errno) +
             (errno == EAFNOSUPPORT ? " (this kernel has no SocketCAN; load the can and can-raw modules)" : "");
      return false;
    }
    ifreq ifr{};
    if (interface_.size() >= IFNAMSIZ) {
      ::close(s);
      *why = "CAN interface name '" + interface_ + "' is too long";
      return false;
    }
    std::strncpy(ifr.ifr_name, interface_.c_str(), IFNAMSIZ - 1);
    if (::ioctl(s, SIOCGIFINDEX, &ifr) < 0) {
      *why = "no CAN interface '" + interface_ + "': " + errno_text(errno);
      ::close(s);
      return false;
    }
    std::vector<can_filter> kf;
    for (const Filter& f : filters_) kf.push_back(can_filter{f.id, f.mask | CAN_EFF_FLAG | CAN_RTR_FLAG});
    if (!kf.empty() &&
        ::setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, kf.data(), socklen_t(kf.size() * sizeof(can_filter))) < 0) {
      *why = interface_ + ": CAN_RAW_FILTER: " + errno_text(errno);
      ::close(s);
      return false;
    }
    if (error_frames_) {
      can_err_mask_t m = CAN_ERR_MASK;
      ::setsockopt(s, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &m, sizeof m);
    }
    int one = 1;
    ::setsockopt(s, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one);
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (::bind(s, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) {
      *why = interface_ + ": bind: " + errno_text(errno);
      ::close(s);
      return false;
    }
    fd_ = s;
    return true;
  }
  void close() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

  std::vector<Filter> filters_;
  bool error_frames_;
  int fd_ = -1;
};

// Userspace endpoint: one SOCK_SEQPACKET socket of a connected pair; records are Frames.
class UserspaceBus final : public CanBus {
 public:
  UserspaceBus(const std::string& name, int fd) : CanBus(name), fd_(fd) {}
  ~UserspaceBus() override {
    if (fd_ >= 0) ::close(fd_);
  }
  int fd() const override { return fd_; }
  IoStatus send(const Frame& f) override {
    Frame g = f;
    g.timestamp_ns = realtime_ns();
    ssize_t n = ::send(fd_, &g, sizeof g, MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n == ssize_t(sizeof g)) return IoStatus::kOk;
    int e = n < 0 ? errno : EIO;
    last_error_ = interface_ + ": send: " + errno_text(e);
    if (e == EAGAIN || e == ENOBUFS) return IoStatus::kEmpty;
    return (e == EPIPE || e == ECONNRESET) ? IoStatus::kDown : IoStatus::kError;
  }
  IoStatus receive(Frame& f) override {
    ssize_t n = ::recv(fd_, &f, sizeof f, MSG_DONTWAIT);
    if (n == ssize_t(sizeof f)) return IoStatus::kOk;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return IoStatus::kEmpty;
    last_error_ = interface_ + (n == 0 ? ": peer closed" : ": receive failed");
    return IoStatus::kDown;
  }
  bool reopen() override {
    last_error_ = interface_ + ": a userspace bus cannot be reopened";
    return false;
  }

 private:
  int fd_;
};

}  // namespace

bool socketcan_available(std::string* why) {
  int s = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (s < 0) {
    if (why) *why = std::string("socket(PF_CAN, SOCK_RAW, CAN_RAW): ") + errno_text(errno);
    return false;
  }
  ::close(s);
  return true;
}

std::unique_ptr<CanBus> open_socketcan(const std::string& interface, const std::vector<Filter>& filters,
                                       bool error_frames) {
  return std::make_unique<SocketCanBus>(interface, filters, error_frames);
}

std::pair<std::unique_ptr<CanBus>, std::unique_ptr<CanBus>> make_userspace_pair(const std::string& name) {
  int sv[2];
  if (::socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0, sv) < 0) {
    throw CanError(name + ": socketpair: " + errno_text(errno));
  }
  int big = 1 << 20;
  for (int s : sv) ::setsockopt(s, SOL_SOCKET, SO_SNDBUF, &big, sizeof big);
  return {std::make_unique<UserspaceBus>(name, sv[0]), std::make_unique<UserspaceBus>(name, sv[1])};
}

int wait_readable(const std::vector<CanBus*>& buses, int64_t deadline_ns) {
  std::vector<pollfd> p;
  for (CanBus* b : buses) {
    if (b && b->fd() >= 0) p.push_back(pollfd{b->fd(), POLLIN, 0});
  }
  for (;;) {
    int64_t left = deadline_ns - monotonic_ns();
    timespec ts{};
    if (left > 0) {
      ts.tv_sec = left / 1000000000;
      ts.tv_nsec = left % 1000000000;
    }
    int n = ::ppoll(p.data(), p.size(), &ts, nullptr);
    if (n >= 0) return n;
    if (errno != EINTR) return 0;
  }
}

}  // namespace qm::can
