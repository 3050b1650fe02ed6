// qm_redrive: one process's node (qm_wbc, qm_admittance or qm_estimator) fed the inputs of a
// recorded run, in lockstep, in-process. The log's input events are published in log order on an
// in-process memq:// bus with their payloads untouched; after each one the bus is drained, so the
// node answers exactly as it did live (every consumer sees the channels of one multicast group in
// send order, the order the logger recorded). What the node publishes is written to --out as an
// LCM log, each event stamped with the receive time of the input that caused it.
// `qm redrive` (python/qmtools/redrive.py) runs this and compares the outputs with the logged ones.
//
//   qm_redrive --log run.lcmlog --out redriven.lcmlog wbc --config config/wbc.toml ... --mode ours
//
// The process's flags after the subcommand are those of its own main (qm_wbc --help...).
#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <lcm/lcm-cpp.hpp>

#include "qm/common/log_reader.hpp"
#include "qm/admittance/admittance_node.hpp"
#include "qm/common/channels.hpp"
#include "qm/estimator/estimator_node.hpp"
#include "qm/wbc/level_rows.hpp"
#include "qm/wbc/wbc_node.hpp"

namespace {

// Writes every message of the output channels into an LCM log.
class OutputRecorder {
 public:
  OutputRecorder(lcm::LCM& lcm, const std::vector<std::string>& channels, lcm::LogFile& out) : out_(out) {
    for (const auto& c : channels) lcm.subscribe(c, &OutputRecorder::on, this);
  }
  void set_time(int64_t t) { time_ = t; }
  long written() const { return written_; }
  bool ok() const { return ok_; }

 private:
  void on(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
    lcm::LogEvent ev;
    ev.eventnum = written_;
    ev.timestamp = time_;
    ev.channel = channel;
    ev.datalen = int32_t(rbuf->data_size);
    ev.data = rbuf->data;
    if (out_.writeEvent(&ev) != 0) ok_ = false;
    ++written_;
  }
  lcm::LogFile& out_;
  int64_t time_ = 0;
  long written_ = 0;
  bool ok_ = true;
};

struct Input {
  std::string channel;
  std::vector<uint8_t> data;
  int64_t timestamp;
  int64_t seq;  // the tick it belongs to
  int stage;    // its place in the tick
};

// Where a channel's message sits in a lockstep tick: the order in which the stack produces them,
// each one caused by the ones before it. -1: a channel without a seq.
int stage_of(const std::string& channel) {
  using namespace qm::channel;
  static const char* const order[] = {kRobotState, kSimTruth, kBaseState, kProxy, kWbcDebug, kJointCommand};
  for (int i = 0; i < 6; ++i)
    if (channel == order[i]) return i;
  return -1;
}

// The input events of the log. In tick order (default): by seq, then by stage, so that every
// message comes after the ones that caused it. The logger's own order can differ from what a
// process saw: messages of two senders that are in flight at the same time may reach two sockets
// in either order (seen in lockstep logs: a BASE_STATE logged after the PROXY computed from it).
// A message without a seq (OPERATOR_CMD) keeps its place after the event logged before it.
// log_order: as logged.
std::vector<Input> read_inputs(qm::LogReader& in, const std::set<std::string>& inputs, bool log_order) {
  std::vector<Input> out;
  int64_t seq = -1;
  int stage = -1;
  while (const qm::LogEventView* ev = in.next()) {
    const int s = stage_of(ev->channel);
    if (s >= 0 && ev->datalen >= 16) {
      const auto* d = static_cast<const uint8_t*>(ev->data);
      uint64_t v = 0;
      for (int i = 8; i < 16; ++i) v = (v << 8) | d[i];  // the int64 seq after the fingerprint, big-endian
      seq = int64_t(v);
      stage = s;
    }
    if (!inputs.count(ev->channel)) continue;
    const auto* d = static_cast<const uint8_t*>(ev->data);
    out.push_back({ev->channel, std::vector<uint8_t>(d, d + ev->datalen), ev->timestamp, seq, stage});
  }
  if (!log_order) {
    std::stable_sort(out.begin(), out.end(),
                     [](const Input& a, const Input& b) { return a.seq != b.seq ? a.seq < b.seq : a.stage < b.stage; });
  }
  return out;
}

struct Process {
  std::vector<std::string> inputs;
  std::vector<std::string> outputs;
};

}  // namespace

// --explain: every equality row of the tick the WBC node solved last, and its active inequalities.
void explain_tick(const qm::wbc::WbcNode& node) {
  const qm::wbc::WholeBodyController& c = node.controller();
  std::printf("qm_redrive: seq %lld, mode %s: level task row: asked, achieved (achieved - asked)\n",
              (long long)node.last_solved_seq(), qm::wbc::mode_name(c.config().mode));
  for (const qm::wbc::RowReport& r : qm::wbc::level_rows(c.levels(), c.solution()))
    std::printf("  %d %-24s %2d: %12.4f %12.4f (%+.4f)\n", r.level, r.task.c_str(), r.row, r.asked, r.achieved,
                r.achieved - r.asked);
  for (const qm::wbc::TaskInequalities& t : qm::wbc::level_inequalities(c.levels(), c.solution()))
    std::printf("  %d %-24s inequalities: %d of %d active, worst violation %.3g\n", t.level, t.task.c_str(), t.active,
                t.rows, t.worst_violation);
}

int main(int argc, char** argv) {
  CLI::App app{"qm_redrive: feed a log's inputs to one node in lockstep, record what it publishes"};
  std::string log_path, out_path;
  app.add_option("--log", log_path, "recorded run (LCM log)")->required()->check(CLI::ExistingFile);
  app.add_option("--out", out_path, "LCM log of the node's outputs")->required();
  bool log_order = false;
  app.add_flag("--log-order", log_order, "feed the inputs in the logger's order, not in tick order");
  app.require_subcommand(1);

  qm::wbc::WbcNodeOptions wbc;
  qm::StandardFlags wbc_flags;
  wbc_flags.name = "wbc";
  CLI::App* w = app.add_subcommand("wbc", "qm_wbc's node; its flags as qm_wbc's");
  qm::add_standard_flags(*w, wbc_flags);
  std::vector<int64_t> inject;
  qm::wbc::add_node_options(*w, wbc, inject);
  std::vector<int64_t> explain;
  w->add_option("--explain", explain,
                "print, for the tick of this seq (repeatable), every equality row of every level: what it asked "
                "and what the solution gave it, and each task's active inequalities");

  qm::admittance::AdmittanceNodeOptions adm;
  qm::StandardFlags adm_flags;
  adm_flags.name = "admittance";
  CLI::App* a = app.add_subcommand("admittance", "qm_admittance's node; its flags as qm_admittance's");
  qm::add_standard_flags(*a, adm_flags);
  qm::admittance::add_node_options(*a, adm);

  qm::estimator::EstimatorNodeOptions est;
  qm::StandardFlags est_flags;
  est_flags.name = "estimator";
  CLI::App* e = app.add_subcommand("estimator", "qm_estimator's node; its flags as qm_estimator's");
  qm::add_standard_flags(*e, est_flags);
  qm::estimator::add_node_options(*e, est);
  CLI11_PARSE(app, argc, argv);
  qm::wbc::apply_fault_injection(inject, wbc);

  using namespace qm::channel;
  Process p;
  std::string name;
  if (w->parsed()) {
    p = {{kRobotState, kBaseState, kProxy, kOperatorCommand}, {kJointCommand, kWbcDebug}};
    name = wbc_flags.name;
  } else if (a->parsed()) {
    p = {{kRobotState, kBaseState, kOperatorCommand, kWbcDebug}, {kProxy}};
    name = adm_flags.name;
  } else {
    p = {{kRobotState, kOperatorCommand, kSimTruth}, {kBaseState}};
    name = est_flags.name;
  }
  const std::set<std::string> inputs(p.inputs.begin(), p.inputs.end());

  qm::LogReader in(log_path);  // not lcm::LogFile, which crashes on some corrupt logs
  if (!in.good()) {
    std::fprintf(stderr, "qm_redrive: cannot read %s\n", log_path.c_str());
    return 2;
  }
  lcm::LogFile out(out_path, "w");
  if (!out.good()) {
    std::fprintf(stderr, "qm_redrive: cannot write %s\n", out_path.c_str());
    return 2;
  }
  try {
    lcm::LCM bus("memq://");
    if (!bus.good()) throw std::runtime_error("cannot open memq:// LCM");
    std::atomic<bool> stop{false};
    const qm::NodeContext ctx{bus, qm::monotonic_clock(), stop, name};
    OutputRecorder recorder(bus, p.outputs, out);
    std::unique_ptr<qm::wbc::WbcNode> wbc_node;
    std::unique_ptr<qm::admittance::AdmittanceNode> adm_node;
    std::unique_ptr<qm::estimator::EstimatorNode> est_node;
    if (w->parsed()) {
      wbc_node = std::make_unique<qm::wbc::WbcNode>(wbc, ctx);
    } else if (a->parsed()) {
      adm_node = std::make_unique<qm::admittance::AdmittanceNode>(adm, ctx);
    } else {
      est_node = std::make_unique<qm::estimator::EstimatorNode>(est, ctx);
    }
    const std::vector<Input> events = read_inputs(in, inputs, log_order);
    if (!in.warning().empty()) std::fprintf(stderr, "qm_redrive: %s: %s\n", log_path.c_str(), in.warning().c_str());
    long fed = 0;
    std::set<int64_t> to_explain(explain.begin(), explain.end());
    for (const Input& ev : events) {
      recorder.set_time(ev.timestamp);
      bus.publish(ev.channel, ev.data.data(), unsigned(ev.data.size()));
      // Every queued message, and whatever the node publishes in turn (bounded).
      for (int n = 0; n < 10000 && bus.handleTimeout(0) > 0; ++n) {
      }
      ++fed;
      if (wbc_node && to_explain.erase(wbc_node->last_solved_seq())) explain_tick(*wbc_node);
    }
    for (int64_t seq : to_explain)
      std::fprintf(stderr, "qm_redrive: --explain %lld: no such tick was solved\n", (long long)seq);
    if (!recorder.ok()) throw std::runtime_error("writing " + out_path + " failed");
    std::printf("qm_redrive: %s: fed %ld input events, recorded %ld output events\n", name.c_str(), fed,
                recorder.written());
  } catch (const std::exception& ex) {
    std::fprintf(stderr, "qm_redrive: %s\n", ex.what());
    return 2;
  }
  return 0;
}
