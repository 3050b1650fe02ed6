# Run after lcm-gen (cmake -DHEADERS="a.hpp;b.hpp" -P harden_decoders.cmake): makes the generated
# C++ decoders refuse a string whose length field is below 1. lcm-gen 1.3.1 checks only that the
# length fits the buffer, so a length of 0 made std::string::assign throw std::length_error
# (SIZE_MAX bytes) and a length of INT32_MIN read 2 GB past the packet (SIGSEGV): one hostile
# packet ended any process that decoded it (found by tests/fuzz/lcm_messages). A valid string
# always counts its terminating NUL, so its length is at least 1.
foreach(h ${HEADERS})
  file(READ ${h} text)
  string(REGEX REPLACE "if\\(__([A-Za-z0-9_]+)_len__ > maxlen - pos\\) return -1;"
                       "if(__\\1_len__ < 1 || __\\1_len__ > maxlen - pos) return -1;" hardened "${text}")
  string(FIND "${text}" "_len__ > maxlen - pos" has_strings)
  string(FIND "${hardened}" "_len__ < 1 ||" was_hardened)
  if(has_strings GREATER -1 AND was_hardened EQUAL -1)
    message(FATAL_ERROR "harden_decoders: ${h} has string fields but the length check was not found")
  endif()
  file(WRITE ${h} "${hardened}")
endforeach()
