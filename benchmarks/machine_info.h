// What every benchmark report says about the run: the CPU, how busy the shared machine was,
// and the date.
#pragma once

#include <ctime>
#include <fstream>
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

}  // namespace meshlod::bench
