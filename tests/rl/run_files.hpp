#pragma once
// What the trainer and SAC tests share: a temporary run directory and metrics.csv rows without the wall-clock
// columns (which differ between any two runs).

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace koop::test {

/// A directory under the system's temp dir, named by `tag` and the process, removed on both ends of its life.
struct TempDir {
  explicit TempDir(const std::string& tag)
      : path(std::filesystem::temp_directory_path() / ("koop-" + tag + "-" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path);
  }
  ~TempDir() { std::filesystem::remove_all(path); }
  std::string str() const { return path.string(); }
  std::filesystem::path path;
};

/// The data rows of metrics.csv without the columns whose name holds "second".
inline std::vector<std::string> metrics_without_times(const std::filesystem::path& csv) {
  std::ifstream in(csv);
  std::string line;
  std::vector<std::string> rows, header;
  std::getline(in, line);
  std::stringstream hs(line);
  for (std::string h; std::getline(hs, h, ',');) header.push_back(h);
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    std::string row, cell;
    for (std::size_t i = 0; std::getline(ls, cell, ','); ++i)
      if (header[i].find("second") == std::string::npos) row += cell + ",";
    rows.push_back(row);
  }
  return rows;
}

}  // namespace koop::test
