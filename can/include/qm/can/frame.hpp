#pragma once
// One classical CAN frame as the drivers and codecs see it (no SocketCAN types here, so the
// codecs stay pure and testable anywhere).
#include <array>
#include <cstdint>
#include <string>

namespace qm::can {

struct Frame {
  uint32_t id = 0;  // 11-bit standard id (29-bit if extended)
  uint8_t len = 0;  // 0..8
  std::array<uint8_t, 8> data{};
  bool extended = false;
  bool rtr = false;
  bool error = false;        // a SocketCAN error frame (id holds CAN_ERR_* class bits)
  int64_t timestamp_ns = 0;  // receive time (kernel timestamp where available), CLOCK_REALTIME
};

// "123#DEADBEEF" (candump -L / cansend form)
std::string to_string(const Frame& f);

}  // namespace qm::can
