#pragma once
// Per-tick timestamps for finding where the 1 kHz loop's time goes (docs/performance.md).
// Off unless the environment names a directory in QM_TRACE_DIR: then each process keeps one
// record (event, seq, CLOCK_MONOTONIC ns) per call of record() in memory it allocated at start,
// and writes <QM_TRACE_DIR>/<process>.trace.csv when it exits. All processes of one machine
// share the clock, so `python -m qmtools.looptrace <dir>` lines the files up by seq and reports
// every stage and hop of a tick. Recording costs a clock read and a store; nothing allocates.
#include <cstdint>
#include <string>

namespace qm::trace {

// The points of a tick, in the order a tick passes them.
enum class Event : uint8_t {
  kHalTickStart,       // the HAL starts the tick that applies the answer to state k
  kHalPhysicsDone,     // the backend took that command (sim: the physics step is done)
  kHalStatePublished,  // ROBOT_STATE seq k handed to LCM, after the physics step
  kEstimatorIn,        // the estimator received ROBOT_STATE k
  kEstimatorOut,       // BASE_STATE k handed to LCM
  kAdmittanceIn,       // the admittance holds ROBOT_STATE and BASE_STATE of k
  kAdmittanceOut,      // PROXY k handed to LCM
  kWbcIn,              // the WBC holds every input of k
  kWbcOut,             // JOINT_CMD k handed to LCM
  kHalCommandIn,       // the HAL accepted the JOINT_CMD answering k
  kStandIn,            // the stand controller received ROBOT_STATE k
  kStandOut,           // its JOINT_CMD k handed to LCM
  kCount
};

const char* event_name(Event e);

// Reads QM_TRACE_DIR; with it set, reserves room for `capacity` records and arranges for the
// file to be written at exit (or by flush()). Safe to call more than once (composed nodes).
void enable_from_environment(const std::string& process, std::size_t capacity = 1 << 21);
bool enabled();
void record(Event e, int64_t seq);
// Writes the file now (and again at exit, then with all records). Returns false on an I/O error.
bool flush();

}  // namespace qm::trace
