// Checkpoint files (docs/FORMAT.md "Checkpoint files"): the state of a long run's loop, saved beside its output as
// OUTPUT.checkpoint when the run is interrupted, so that `--resume` continues it. The file holds a fingerprint of
// the run it belongs to -- the tool and its build, its effective configuration without the options that name
// outputs or only change messages, and the sha256 of every input -- and a run with another fingerprint refuses it,
// saying what differs. The state itself is the stage's (opaque bytes); this module only keeps it. Written
// atomically (core/atomic_file.hpp), so an interrupted or failed write leaves the previous file or none.
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include "cli/tool.hpp"

namespace lpbf::cli {

// OUTPUT.checkpoint, beside the output ("bed.vtkhdf" -> "bed.vtkhdf.checkpoint").
std::filesystem::path checkpoint_path(const std::filesystem::path& output);

// The fingerprint of the tool's run: "tool=lpbf-<name> <version> (git <sha>)", the effective configuration's lines
// except the options `ignored` names (without "--": "output", "report", "quiet"), and "input=<sha256>  <path>" for
// each input. Call it after every option has its final value.
std::string checkpoint_fingerprint(const Tool& tool, const std::vector<std::filesystem::path>& inputs,
                                   const std::vector<std::string>& ignored);

// Writes `state` with its fingerprint to `path` (atomically); throws lpbf::Error naming the file.
void write_checkpoint(const std::filesystem::path& path, const std::string& fingerprint, const std::string& state);

// The state in `path`, if the file is a checkpoint of this format version whose fingerprint is `fingerprint`.
// Throws lpbf::Error naming the file otherwise: not a checkpoint, corrupt (its checksum), another version, or the
// checkpoint of another run (the first setting that differs, as "there" and "here").
std::string read_checkpoint(const std::filesystem::path& path, const std::string& fingerprint);

}  // namespace lpbf::cli
