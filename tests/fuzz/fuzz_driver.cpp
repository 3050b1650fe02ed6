// qm's fuzz driver: runs one libFuzzer-style target (fuzz_target.hpp) over its corpus and over
// seeded mutations of it, a bounded number of times. No coverage feedback: the mutations are the
// kinds that break binary decoders and parsers (bit flips, interesting numbers in big-endian
// doubles and length fields, insertions, deletions, truncations, splices), drawn from a fixed
// seed so that every run, and every failure, repeats.
//
//   fuzz_can_frames --runs 1000000 --corpus tests/fuzz/corpus/can_frames
//   fuzz_can_frames --reproduce failure-can_frames-1a2b3c   # one saved input
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "fuzz_target.hpp"

extern "C" __attribute__((weak)) int LLVMFuzzerInitialize(int* argc, char*** argv);

namespace qm::fuzz {
namespace {

std::string g_target = "fuzz";
std::string g_input;           // the input being run, for the failure file
char g_crash_path[4096] = "";  // where a signal handler writes it (precomputed: async-signal-safe)
std::filesystem::path g_failure_dir = ".";
// The driver's own messages: the real stderr, while the target's (its nodes name every refused
// input, thousands of lines a second) goes to /dev/null unless --verbose.
int g_err_fd = 2;
FILE* g_err = stderr;

void on_fatal_signal(int sig) {
  // Only async-signal-safe calls: the input goes to a file, then the signal's default action.
  const int fd = ::open(g_crash_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd >= 0) {
    ssize_t ignored = ::write(fd, g_input.data(), g_input.size());
    (void)ignored;
    ::close(fd);
  }
  const char msg[] = "fuzz: fatal signal; the input is saved in ";
  ssize_t ignored = ::write(g_err_fd, msg, sizeof msg - 1);
  ignored = ::write(g_err_fd, g_crash_path, std::strlen(g_crash_path));
  ignored = ::write(g_err_fd, "\n", 1);
  (void)ignored;
  ::raise(sig);  // SA_RESETHAND: the default action now
}

std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + p.string());
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

uint64_t fnv1a(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

void put_be(std::string& buf, std::size_t at, uint64_t v, int bytes) {
  for (int i = 0; i < bytes && at + i < buf.size(); ++i) buf[at + i] = char(v >> (8 * (bytes - 1 - i)));
}

// One mutation of `buf`; `other` is another corpus entry, for splices.
void mutate_once(std::string& buf, const std::string& other, std::mt19937_64& rng, std::size_t max_len) {
  const auto below = [&](std::size_t n) { return n == 0 ? std::size_t(0) : std::size_t(rng() % n); };
  static const double kDoubles[] = {std::numeric_limits<double>::quiet_NaN(),
                                    std::numeric_limits<double>::infinity(),
                                    -std::numeric_limits<double>::infinity(),
                                    1e308,
                                    -1e308,
                                    0.0,
                                    -0.0,
                                    5e-324,
                                    1e9,
                                    -1e9,
                                    -1.0};
  static const int64_t kInts[] = {0,
                                  1,
                                  -1,
                                  0x7f,
                                  0x80,
                                  0xff,
                                  0x7fff,
                                  0xffff,
                                  0x10000,
                                  0x7fffffff,
                                  int64_t(0x80000000u),
                                  int64_t(0xffffffffu),
                                  1 << 20,
                                  1 << 28};
  switch (rng() % 10) {
    case 0:  // flip a bit
      if (!buf.empty()) buf[below(buf.size())] ^= char(1u << (rng() % 8));
      break;
    case 1: {  // an interesting byte
      static const unsigned char kBytes[] = {0, 1, 0x7f, 0x80, 0xff};
      if (!buf.empty()) buf[below(buf.size())] = char(kBytes[rng() % 5]);
      break;
    }
    case 2:  // a random byte
      if (!buf.empty()) buf[below(buf.size())] = char(rng());
      break;
    case 3: {  // insert random bytes
      const std::size_t n = 1 + rng() % 8;
      std::string ins(n, '\0');
      for (char& c : ins) c = char(rng());
      buf.insert(below(buf.size() + 1), ins);
      break;
    }
    case 4:  // erase a range
      if (!buf.empty()) {
        const std::size_t at = below(buf.size());
        buf.erase(at, 1 + rng() % 16);
      }
      break;
    case 5:  // truncate
      buf.resize(below(buf.size() + 1));
      break;
    case 6: {  // an interesting double, big-endian as LCM encodes it
      const double d = kDoubles[rng() % (sizeof kDoubles / sizeof kDoubles[0])];
      uint64_t bits;
      std::memcpy(&bits, &d, 8);
      if (buf.size() >= 8) put_be(buf, below(buf.size() - 7), bits, 8);
      break;
    }
    case 7: {  // an interesting integer (a length, a count, an id), 1, 2, 4 or 8 bytes wide
      const int width = 1 << (rng() % 4);
      const int64_t v = kInts[rng() % (sizeof kInts / sizeof kInts[0])] * ((rng() & 1) ? 1 : -1);
      if (buf.size() >= std::size_t(width)) put_be(buf, below(buf.size() - width + 1), uint64_t(v), width);
      break;
    }
    case 8:  // copy a chunk elsewhere
      if (buf.size() >= 2) {
        const std::size_t from = below(buf.size()), n = 1 + below(std::min<std::size_t>(32, buf.size() - from));
        const std::string chunk = buf.substr(from, n);
        buf.insert(below(buf.size() + 1), chunk);
      }
      break;
    case 9:  // splice with another input
      buf = buf.substr(0, below(buf.size() + 1)) + other.substr(below(other.size() + 1));
      break;
  }
  if (buf.size() > max_len) buf.resize(max_len);
}

void run_one(const std::string& input) {
  g_input = input;
  LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(g_input.data()), g_input.size());
}

}  // namespace

void fuzz_fail(const std::string& what) {
  std::error_code ec;
  std::filesystem::create_directories(g_failure_dir, ec);
  char name[64];
  std::snprintf(name, sizeof name, "failure-%s-%016llx", g_target.c_str(), (unsigned long long)fnv1a(g_input));
  const std::filesystem::path path = g_failure_dir / name;
  std::ofstream(path, std::ios::binary).write(g_input.data(), std::streamsize(g_input.size()));
  std::fprintf(g_err, "%s: property failed: %s\n  input (%zu bytes) saved in %s\n  reproduce: fuzz_%s --reproduce %s\n",
               g_target.c_str(), what.c_str(), g_input.size(), path.c_str(), g_target.c_str(), path.c_str());
  std::fflush(g_err);
  std::exit(1);
}

}  // namespace qm::fuzz

int main(int argc, char** argv) {
  using namespace qm::fuzz;
  g_target = std::filesystem::path(argv[0]).filename().string();
  if (g_target.rfind("fuzz_", 0) == 0) g_target = g_target.substr(5);
  CLI::App app{"qm fuzz target '" + g_target + "': seeded mutations of a corpus, a bounded number of runs"};
  long long runs = 100000;
  uint64_t seed = 1;
  std::size_t max_len = 4096;
  std::vector<std::string> corpus_dirs, reproduce;
  std::string write_seeds, failure_dir = ".";
  bool verbose = false;
  app.add_option("--runs", runs, "mutated inputs to run (after every corpus input once)")->capture_default_str();
  app.add_option("--seed", seed, "seed of the mutations")->capture_default_str();
  app.add_option("--corpus", corpus_dirs, "a directory of inputs (repeatable); the built-in seeds are always in");
  app.add_option("--max-len", max_len, "longest input [bytes]")->capture_default_str();
  app.add_option("--failure-dir", failure_dir, "where an input whose property failed is saved")->capture_default_str();
  app.add_option("--write-seeds", write_seeds, "write the built-in seeds into this directory and exit");
  app.add_option("--reproduce", reproduce, "run only these input files, once each");
  app.add_flag("--verbose", verbose, "keep the target's own stderr (default: /dev/null; --reproduce keeps it)");
  CLI11_PARSE(app, argc, argv);
  if (!verbose && reproduce.empty() && write_seeds.empty()) {
    g_err_fd = ::dup(2);
    const int null = ::open("/dev/null", O_WRONLY);
    if (g_err_fd >= 0 && null >= 0) {
      ::dup2(null, 2);
      ::close(null);
      g_err = ::fdopen(g_err_fd, "w");
    } else {
      g_err_fd = 2;
    }
  }
  g_failure_dir = failure_dir;
  {
    std::error_code ec;  // the signal handler cannot create it
    std::filesystem::create_directories(g_failure_dir, ec);
  }
  std::snprintf(g_crash_path, sizeof g_crash_path, "%s/crash-%s", failure_dir.c_str(), g_target.c_str());
  // On an alternate stack, so that a stack overflow still saves its input.
  static std::vector<char> alt_stack(1 << 16);
  stack_t ss{};
  ss.ss_sp = alt_stack.data();
  ss.ss_size = alt_stack.size();
  ::sigaltstack(&ss, nullptr);
  for (int sig : {SIGSEGV, SIGABRT, SIGFPE, SIGBUS, SIGILL}) {
    struct sigaction sa {};
    sa.sa_handler = on_fatal_signal;
    sa.sa_flags = SA_ONSTACK | SA_RESETHAND;
    ::sigaction(sig, &sa, nullptr);
  }
  if (LLVMFuzzerInitialize) LLVMFuzzerInitialize(&argc, &argv);

  try {
    if (!write_seeds.empty()) {
      std::filesystem::create_directories(write_seeds);
      const std::vector<std::string> s = seeds();
      for (std::size_t i = 0; i < s.size(); ++i) {
        char name[32];
        std::snprintf(name, sizeof name, "seed-%03zu", i);
        std::ofstream(std::filesystem::path(write_seeds) / name, std::ios::binary)
            .write(s[i].data(), std::streamsize(s[i].size()));
      }
      std::printf("%s: wrote %zu seeds to %s\n", g_target.c_str(), s.size(), write_seeds.c_str());
      return 0;
    }
    if (!reproduce.empty()) {
      for (const std::string& f : reproduce) run_one(read_file(f));
      std::printf("%s: %zu inputs ran, no property failed\n", g_target.c_str(), reproduce.size());
      return 0;
    }
    std::vector<std::string> corpus = seeds();
    for (const std::string& dir : corpus_dirs) {
      if (!std::filesystem::is_directory(dir)) throw std::runtime_error("--corpus " + dir + ": not a directory");
      std::vector<std::filesystem::path> files;
      for (const auto& e : std::filesystem::directory_iterator(dir))
        if (e.is_regular_file()) files.push_back(e.path());
      std::sort(files.begin(), files.end());  // a fixed order: the same seed gives the same run
      for (const auto& f : files) corpus.push_back(read_file(f));
    }
    if (corpus.empty()) corpus.emplace_back();
    const auto t0 = std::chrono::steady_clock::now();
    for (const std::string& c : corpus) run_one(c);
    std::mt19937_64 rng(seed);
    const long long report_every = std::max(1LL, runs / 10);
    for (long long i = 0; i < runs; ++i) {
      std::string buf = corpus[rng() % corpus.size()];
      const std::string& other = corpus[rng() % corpus.size()];
      for (int m = 1 + int(rng() % 4); m > 0; --m) mutate_once(buf, other, rng, max_len);
      run_one(buf);
      if ((i + 1) % report_every == 0 && runs >= 100000) {
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::fprintf(g_err, "%s: %lld/%lld runs, %.0f/s\n", g_target.c_str(), i + 1, runs, (i + 1) / s);
        std::fflush(g_err);
      }
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("%s: %lld executions (%zu corpus inputs + %lld mutated, seed %llu) in %.1f s (%.0f/s), 0 failures\n",
                g_target.c_str(), (long long)corpus.size() + runs, corpus.size(), runs, (unsigned long long)seed, s,
                (double(corpus.size()) + double(runs)) / std::max(s, 1e-9));
  } catch (const std::exception& e) {
    std::fprintf(g_err, "%s: %s\n", g_target.c_str(), e.what());
    return 2;
  }
  return 0;
}
