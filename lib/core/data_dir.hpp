// The data directory: materials/, powders/, parts/ and cases/ (data/ of the source tree, share/lpbf/data of an
// installed copy), where a material name ("316L") or a powder name ("316L-15-45") is looked up.
#pragma once
#include <filesystem>
#include <string>

namespace lpbf {

struct DataDir {
  std::filesystem::path path;
  std::string origin;  // "LPBF_DATA_DIR" (environment), "installed" (beside the executable) or "source tree"
};

// The first of: $LPBF_DATA_DIR if set and not empty; <directory of the running executable>/../share/lpbf/data if
// it exists (an installed copy: PREFIX/bin/lpbf-* and PREFIX/share/lpbf/data, the relative path taken from the
// install layout at configure time); else the source tree's data/ the library was compiled from (a build tree).
// docs/INSTALL.md says why.
DataDir data_dir();

}  // namespace lpbf
