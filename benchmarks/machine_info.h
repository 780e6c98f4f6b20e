// What every benchmark report says about the run: the CPU, how busy the shared machine was,
// and the date; and the peak memory of a call.
#pragma once

#include <malloc.h>

#include <algorithm>
#include <ctime>
#include <fstream>
#include <stdexcept>
#include <string>

namespace meshlod::bench {

inline std::string cpu_model() {
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string line;
  while (std::getline(cpuinfo, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown CPU";
}

// The 1-minute load average: how busy the shared machine was while the timings ran.
inline std::string load_average() {
  std::ifstream loadavg("/proc/loadavg");
  std::string one_minute = "unknown";
  loadavg >> one_minute;
  return one_minute;
}

inline std::string today() {
  const std::time_t now = std::time(nullptr);
  char date[16];
  std::strftime(date, sizeof date, "%Y-%m-%d", std::localtime(&now));
  return date;
}

// Physical memory, in GB.
inline double memory_gb() {
  std::ifstream meminfo("/proc/meminfo");
  std::string key;
  double kb = 0;
  meminfo >> key >> kb;  // first line: "MemTotal: N kB"
  return kb / (1024.0 * 1024.0);
}

// A field of /proc/self/status, in bytes.
inline double status_bytes(const std::string& field) {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind(field + ":", 0) == 0) return 1024.0 * std::stod(line.substr(field.size() + 1));
  throw std::runtime_error("/proc/self/status has no " + field);
}

// Peak resident memory of a call over the resident memory just before it. Freed heap memory is
// returned to the system first, or the call could reuse pages already counted in the baseline.
class PeakMemory {
 public:
  PeakMemory() {
    malloc_trim(0);
    std::ofstream("/proc/self/clear_refs") << "5";  // VmHWM restarts from the current VmRSS
    baseline_ = status_bytes("VmRSS");
    file_baseline_ = status_bytes("RssFile");
  }
  double increase() const { return std::max(0.0, status_bytes("VmHWM") - baseline_); }
  // File-backed pages the call brought in: code and data read from binaries and libraries on
  // their first use, which a first call pays and a second does not.
  double files_paged_in() const { return std::max(0.0, status_bytes("RssFile") - file_baseline_); }

 private:
  double baseline_ = 0, file_baseline_ = 0;
};

}  // namespace meshlod::bench
