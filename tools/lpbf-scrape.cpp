// lpbf-scrape: remove the particles whose centroid lies above the layer top (or --height) from a deposited bed,
// and report how many went and the layer's packing fraction after scraping (lib/stages/scrape.hpp).
#include <sstream>

#include "cli/tool.hpp"
#include "core/error.hpp"
#include "io/stage_file.hpp"
#include "stages/scrape.hpp"

using namespace lpbf;

int main(int argc, char** argv) {
  cli::Tool tool("scrape", "Scrape a deposited bed: remove every particle whose centroid is above the layer top");
  auto& app = tool.app();
  std::string input, output;
  stages::ScrapeOptions o;
  app.add_option("BED", input, "Deposited bed (.vtkhdf, from lpbf-deposit)")->required();
  app.add_option("-o,--output", output, "Scraped bed (.vtkhdf)")->required();
  auto* height = cli::add_quantity(app, "--height", o.height, units::length,
                                   "Scrape height (default: the layer top stored in the bed)");
  height->default_str("layer top");
  app.add_option("--contact-tolerance", o.contact_tolerance,
                 "Gap / mean diameter below which two particles count as touching (coordination)")
      ->capture_default_str();
  return tool.run(argc, argv, [&](cli::Tool& t) {
    t.check_outputs({input}, {output});
    o.use_layer_top = app.count("--height") == 0;
    const auto bed = io::read_stage_file(input);
    // A deposited bed (or one scraped already: scraping again is idempotent); after the scan the layer is fused.
    if (bed.stage != "deposit" && bed.stage != "scrape")
      throw Error(input + ": is a '" + bed.stage + "' file; lpbf-scrape scrapes a deposited bed (from lpbf-deposit)");
    stages::ScrapeResult res;
    try {
      res = stages::scrape(bed, o);
    } catch (const UsageError&) {
      throw;
    } catch (const Error& e) {
      throw Error(input + ": " + e.what());
    }
    res.bed.provenance = t.provenance({input}, bed.provenance.seed);
    res.bed.parameters = t.effective_config();
    io::write_stage_file(output, res.bed);
    const auto& m = res.metrics;
    auto& r = t.report();
    r["height_m"] = res.height;
    r["removed"] = res.removed;
    r["removed_not_powder"] = res.removed_not_powder;
    r["particles"] = m.count;
    r["layer_particles"] = m.layer_count;
    r["layer"] = {{"index", res.bed.layer.index},
                  {"thickness_m", res.bed.layer.thickness},
                  {"top_m", res.bed.layer.top},
                  {"substrate_top_m", res.bed.layer.substrate_top}};
    r["packing_fraction_layer"] = m.layer_packing;
    r["coordination_number"] = m.coordination;
    r["max_overlap_over_diameter"] = m.max_overlap;
    nlohmann::json profile = nlohmann::json::array();
    for (const auto& [z, phi] : m.profile) profile.push_back({z, phi});
    r["packing_profile_z_m_fraction"] = profile;
    if (res.removed_not_powder)
      t.warn("removed " + std::to_string(res.removed_not_powder) + " particles that were not loose powder");
    std::ostringstream s;
    s << "removed " << res.removed << " particles above z = " << res.height * 1e3 << " mm; layer packing "
      << m.layer_packing << " (" << m.layer_count << " particles of layer " << res.bed.layer.index << " left)";
    t.info(s.str());
  });
}
