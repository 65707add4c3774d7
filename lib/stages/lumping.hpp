// The cooling's far field, lumped (issue 12, "model no more than the scene needs"): the cold powder and plate away
// from the part, in cubic cells of a grid; each cell's powder becomes one unknown of the implicit solve and its plate
// another (thermal::Lumping: heat capacities summed, links weighted by the affine estimate so the cells keep the
// bed's conductivity, enthalpy changes shared per kg so the energy is exact). A cell is lumped when no particle in it
// or in its 26 neighbours is molten or consolidated (the part, with a cell of margin), and its powder's (its plate's)
// temperatures lie within `tolerance` of each other. What it costs in accuracy: docs/benchmarks/cooling.md.
#pragma once
#include <cstddef>

#include "io/stage_file.hpp"
#include "stages/thermal.hpp"

namespace lpbf::stages {

struct LumpOptions {
  double cell = 0.0;        // m, the cells' edge; 0: nothing is lumped
  double tolerance = 1.0;   // K, the largest temperature spread of a lumped group
};

// The groups of `bed` (its particles in the order of bn, the network built from it) and the weights of bn's links.
thermal::Lumping lump_far_field(const io::StageFile& bed, const thermal::BedNetwork& bn, const LumpOptions& o);

// Particles in a group (the rest are their own unknowns).
std::size_t lumped_particles(const thermal::Lumping& lumping);

}  // namespace lpbf::stages
