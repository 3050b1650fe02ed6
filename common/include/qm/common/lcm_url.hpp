#pragma once
// LCM URLs as qm uses them (no LCM dependency: the supervisor, the nodes and tests share these).
#include <cstdlib>
#include <string>

namespace qm {

// LCM's own default, where neither a flag nor $LCM_DEFAULT_URL names one.
inline constexpr const char* kDefaultLcmUrl = "udpm://239.255.76.67:7667?ttl=0";

// $LCM_DEFAULT_URL if set and not empty, else kDefaultLcmUrl.
inline std::string lcm_url_from_environment() {
  const char* env = std::getenv("LCM_DEFAULT_URL");
  return env && *env ? env : kDefaultLcmUrl;
}

// $QM_TELEMETRY_URL: where a process sends what only logs and tools read (SIM_TRUTH, HEARTBEAT,
// and a composed controller's inner messages), so that the 1 kHz processes on the control bus do
// not wake for it (docs/performance.md). "": unset, everything stays on the control bus.
inline std::string telemetry_url_from_environment() {
  const char* env = std::getenv("QM_TELEMETRY_URL");
  return env && *env ? env : "";
}

// `url` with recv_buf_size=<bytes> added, where it is a udpm URL that does not set one already
// (a socket receive buffer that holds a burst while the process is descheduled). bytes <= 0: unchanged.
inline std::string with_receive_buffer(const std::string& url, int bytes) {
  if (url.rfind("udpm://", 0) != 0 || bytes <= 0) return url;
  if (url.find("recv_buf_size=") != std::string::npos) return url;
  return url + (url.find('?') == std::string::npos ? "?" : "&") + "recv_buf_size=" + std::to_string(bytes);
}

}  // namespace qm
