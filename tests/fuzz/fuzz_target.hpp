#pragma once
// The interface between qm's fuzz targets and the driver that runs them (fuzz_driver.cpp).
//
// A target is libFuzzer's: `int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)`, with
// an optional `int LLVMFuzzerInitialize(int*, char***)`, so that the same file links against
// libFuzzer (clang -fsanitize=fuzzer) where it is installed. Without it, qm's own driver runs
// the target: a seeded mutation loop over the corpus (no coverage feedback), bounded by a run
// count, which the ctests and `./qm fuzz` use (tests/fuzz/README.md).
//
// A target checks properties of what the code under test returns, not only that it does not
// crash; a property that fails calls fuzz_fail(), which keeps the input and ends the run.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);
extern "C" int LLVMFuzzerInitialize(int* argc, char*** argv);

namespace qm::fuzz {

// The target's built-in seeds (valid encodings of what it parses), written by
// `<fuzzer> --write-seeds DIR` into the corpus kept in tests/fuzz/corpus/<target>/.
std::vector<std::string> seeds();

// A property failed on the current input: prints `what`, saves the input, exits 1.
[[noreturn]] void fuzz_fail(const std::string& what);

}  // namespace qm::fuzz
