#include "core/data_dir.hpp"

#include <cstdlib>
#include <system_error>

namespace lpbf {

DataDir data_dir() {
  if (const char* env = std::getenv("LPBF_DATA_DIR"); env != nullptr && *env != '\0') return {env, "LPBF_DATA_DIR"};
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec && exe.has_parent_path()) {
    const std::filesystem::path installed = exe.parent_path() / LPBF_DATA_FROM_BIN;  // "../share/lpbf/data"
    if (std::filesystem::is_directory(installed, ec)) return {installed.lexically_normal(), "installed"};
  }
  return {LPBF_DATA_DIR, "source tree"};
}

}  // namespace lpbf
