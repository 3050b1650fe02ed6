#pragma once
// Decoding an lcm-gen message from untrusted bytes. lcm-gen's C++ decode returns a negative
// value for most bad packets but throws for some: a string whose length field is 0 asks
// std::string::assign for SIZE_MAX bytes (std::length_error). Out of an LCM handler that
// exception ended the process it reached (found by tests/fuzz/lcm_messages). Every decode of
// bytes from a bus or a log goes through here.
#include <exception>

namespace qm {

template <class Message>
bool try_decode(Message& m, const void* data, int size) {
  try {
    return m.decode(data, 0, size) >= 0;
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace qm
