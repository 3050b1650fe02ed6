#pragma once
// A CAN bus endpoint: non-blocking send and receive of classical frames, a file descriptor to
// poll, receive filters, timestamps and error frames. Two implementations:
//   SocketCAN (raw socket on a kernel interface such as can0 or vcan0): what the HAL and the
//     virtual robot use; needs a kernel with AF_CAN.
//   userspace pair (two connected endpoints in one process): fast unit tests anywhere.
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "qm/can/frame.hpp"

namespace qm::can {

class CanError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class IoStatus {
  kOk,     // a frame was sent / received
  kEmpty,  // receive: nothing waiting; send: the transmit queue is full (try later)
  kDown,   // the interface is down or gone (reopen later)
  kError,  // anything else (see last_error())
};

struct Filter {  // accept frames with (id & mask) == (filter id & mask)
  uint32_t id = 0;
  uint32_t mask = 0;
};

class CanBus {
 public:
  virtual ~CanBus() = default;
  const std::string& interface() const { return interface_; }
  const std::string& last_error() const { return last_error_; }
  virtual int fd() const = 0;  // readable when a frame (or an error) waits; -1 when closed
  virtual IoStatus send(const Frame& f) = 0;
  virtual IoStatus receive(Frame& f) = 0;
  // Closes and opens again (after the interface went down). False with last_error() on failure.
  virtual bool reopen() = 0;

 protected:
  explicit CanBus(std::string interface) : interface_(std::move(interface)) {}
  std::string interface_;
  std::string last_error_;
};

// Whether this kernel can open a CAN_RAW socket at all; `why` says why not.
bool socketcan_available(std::string* why = nullptr);

// Opens a raw socket on `interface` with receive filters (empty: everything) and error frames
// (bus-off, controller and protocol errors) delivered as Frame::error. Throws CanError naming the
// interface (no AF_CAN, no such interface, ...).
std::unique_ptr<CanBus> open_socketcan(const std::string& interface, const std::vector<Filter>& filters = {},
                                       bool error_frames = true);

// Two connected endpoints: what one sends, the other receives (in order, timestamped).
std::pair<std::unique_ptr<CanBus>, std::unique_ptr<CanBus>> make_userspace_pair(const std::string& name);

// Waits until one of `buses` is readable or the CLOCK_MONOTONIC deadline passes (a past
// deadline polls once). Returns the number of readable buses (0: timeout).
int wait_readable(const std::vector<CanBus*>& buses, int64_t deadline_ns);

}  // namespace qm::can
