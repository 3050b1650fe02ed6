#include "qm/identification/log_data.hpp"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>

#include <lcm/lcm-cpp.hpp>
#include <qm/joint_command_t.hpp>
#include <qm/robot_state_t.hpp>

#include "qm/common/channels.hpp"
#include "qm/common/lcm_decode.hpp"
#include "qm/common/log_reader.hpp"

namespace qm::ident {

namespace {

// SHA-256 (FIPS 180-4), small and self-contained: the only hash the fitted file needs.
class Sha256 {
 public:
  void update(const unsigned char* p, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
      block_[fill_++] = p[i];
      if (fill_ == 64) {
        compress();
        fill_ = 0;
      }
    }
    bits_ += uint64_t(n) * 8;
  }
  std::string hex() {
    const uint64_t bits = bits_;
    const unsigned char pad = 0x80;
    update(&pad, 1);
    const unsigned char zero = 0;
    while (fill_ != 56) update(&zero, 1);
    unsigned char len[8];
    for (int i = 0; i < 8; ++i) len[i] = (unsigned char)(bits >> (56 - 8 * i));
    update(len, 8);
    char out[65];
    for (int i = 0; i < 8; ++i) std::snprintf(out + 8 * i, 9, "%08x", h_[i]);
    return std::string(out, 64);
  }

 private:
  static uint32_t rotr(uint32_t x, int n) { return (x >> n) | (x << (32 - n)); }
  void compress() {
    static const uint32_t k[64] = {
        0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
        0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
        0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
        0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
        0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
        0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
        0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
        0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2};
    uint32_t w[64];
    for (int i = 0; i < 16; ++i) {
      w[i] = uint32_t(block_[4 * i]) << 24 | uint32_t(block_[4 * i + 1]) << 16 | uint32_t(block_[4 * i + 2]) << 8 |
             uint32_t(block_[4 * i + 3]);
    }
    for (int i = 16; i < 64; ++i) {
      uint32_t s0 = rotr(w[i - 15], 7) ^ rotr(w[i - 15], 18) ^ (w[i - 15] >> 3);
      uint32_t s1 = rotr(w[i - 2], 17) ^ rotr(w[i - 2], 19) ^ (w[i - 2] >> 10);
      w[i] = w[i - 16] + s0 + w[i - 7] + s1;
    }
    uint32_t a = h_[0], b = h_[1], c = h_[2], d = h_[3], e = h_[4], f = h_[5], g = h_[6], h = h_[7];
    for (int i = 0; i < 64; ++i) {
      uint32_t t1 = h + (rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25)) + ((e & f) ^ (~e & g)) + k[i] + w[i];
      uint32_t t2 = (rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22)) + ((a & b) ^ (a & c) ^ (b & c));
      h = g;
      g = f;
      f = e;
      e = d + t1;
      d = c;
      c = b;
      b = a;
      a = t1 + t2;
    }
    h_[0] += a;
    h_[1] += b;
    h_[2] += c;
    h_[3] += d;
    h_[4] += e;
    h_[5] += f;
    h_[6] += g;
    h_[7] += h;
  }
  uint32_t h_[8] = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
  unsigned char block_[64];
  int fill_ = 0;
  uint64_t bits_ = 0;
};

}  // namespace

std::string sha256_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path + ": cannot open");
  Sha256 h;
  std::vector<char> buf(1 << 16);
  while (f) {
    f.read(buf.data(), std::streamsize(buf.size()));
    h.update(reinterpret_cast<const unsigned char*>(buf.data()), std::size_t(f.gcount()));
  }
  return h.hex();
}

LogData read_log(const std::string& path) {
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw InputError(path + ": no such file (or not readable)");
  }
  LogData out;
  out.path = path;
  out.sha256 = sha256_file(path);
  LogReader log(path);  // not lcm::LogFile, which crashes on some corrupt logs (log_reader.hpp)
  if (!log.good()) throw InputError(path + ": not readable as an LCM log");
  std::map<int64_t, StateSample> states;
  std::map<int64_t, JointCommandSample> commands;
  while (const LogEventView* ev = log.next()) {
    ++out.events;
    if (ev->channel == channel::kRobotState) {
      qm::robot_state_t m;
      if (!try_decode(m, ev->data, ev->datalen)) {
        ++out.undecodable;
        continue;
      }
      StateSample s;
      s.seq = m.seq;
      s.t = m.utime * 1e-6;
      for (int i = 0; i < kNumJoints; ++i) {
        s.q[i] = m.q[i];
        s.qd[i] = m.qd[i];
        s.tau[i] = m.tau[i];
      }
      s.clamped_mask = uint32_t(m.clamped_mask);
      s.hal_state = m.hal_state;
      states.emplace(s.seq, s);  // the first of a repeated seq is kept
    } else if (ev->channel == channel::kJointCommand) {
      qm::joint_command_t m;
      if (!try_decode(m, ev->data, ev->datalen)) {
        ++out.undecodable;
        continue;
      }
      JointCommandSample c;
      c.seq = m.seq;
      c.mode = m.mode;
      for (int i = 0; i < kNumJoints; ++i) {
        c.tau_ff[i] = m.tau_ff[i];
        c.q_des[i] = m.q_des[i];
        c.qd_des[i] = m.qd_des[i];
        c.kp[i] = m.kp[i];
        c.kd[i] = m.kd[i];
      }
      commands.emplace(c.seq, c);
    }
  }
  // A corrupt or cut log is read as far as it goes; what was skipped is said (the seq checks
  // below then name the gaps it left).
  if (!log.warning().empty()) std::fprintf(stderr, "qm_fit: %s: %s\n", path.c_str(), log.warning().c_str());

  if (out.events == 0) throw InputError(path + ": not an LCM log, or empty (no event could be read)");
  if (states.empty()) {
    throw InputError(path + ": no ROBOT_STATE message (" + std::to_string(out.events) +
                     " events on other channels): the fit needs the joint states and measured torques");
  }
  out.states.reserve(states.size());
  for (auto& [seq, s] : states) out.states.push_back(s);
  out.commands.reserve(commands.size());
  for (auto& [seq, c] : commands) out.commands.push_back(c);
  return out;
}

}  // namespace qm::ident
