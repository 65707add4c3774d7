// Scan strategies (see hatch.hpp).
#include "geometry/hatch.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>

#include "core/error.hpp"

namespace lpbf::geometry {

Strategy parse_strategy(std::string_view name) {
  if (name == "meander") return Strategy::meander;
  if (name == "stripes") return Strategy::stripes;
  if (name == "chessboard" || name == "islands") return Strategy::chessboard;
  throw UsageError("--strategy: unknown strategy '" + std::string(name) + "' (meander, stripes or chessboard)");
}

double layer_angle(const HatchOptions& o, int layer) {
  const double two_pi = 2.0 * 3.14159265358979323846;
  return std::fmod(o.angle + layer * o.rotation, two_pi);
}

std::vector<ScanLine> scan_lines(const std::vector<Ring>& rings, double spacing) {
  // every edge adds its crossings (j, x) for the lines it spans; half-open in y so vertices count once
  std::vector<std::pair<long, double>> hits;
  for (const auto& r : rings) {
    for (std::size_t i = 0, k = r.size() - 1; i < r.size(); k = i++) {
      const Vec2 &a = r[k], &b = r[i];
      if (a.y() == b.y()) continue;
      const double lo = std::min(a.y(), b.y()), hi = std::max(a.y(), b.y());
      // lines y_j = (j + 1/2) s with lo <= y_j < hi
      const long j0 = static_cast<long>(std::ceil(lo / spacing - 0.5));
      const long j1 = static_cast<long>(std::ceil(hi / spacing - 0.5)) - 1;
      for (long j = j0; j <= j1; ++j) {
        const double y = (static_cast<double>(j) + 0.5) * spacing;
        if (y < lo || y >= hi) continue;
        hits.emplace_back(j, a.x() + (y - a.y()) / (b.y() - a.y()) * (b.x() - a.x()));
      }
    }
  }
  std::sort(hits.begin(), hits.end());
  std::vector<ScanLine> lines;
  for (std::size_t i = 0; i < hits.size();) {
    std::size_t e = i;
    while (e < hits.size() && hits[e].first == hits[i].first) ++e;
    ScanLine line;
    line.y = (static_cast<double>(hits[i].first) + 0.5) * spacing;
    for (std::size_t k = i; k + 1 < e; k += 2) line.intervals.emplace_back(hits[k].second, hits[k + 1].second);
    if (!line.intervals.empty()) lines.push_back(std::move(line));
    i = e;
  }
  return lines;
}

namespace {
// The greedy orderings' one choice rule: whether x has an end nearer p than `best` (a squared distance), and if so
// which (flip: its b end); ties keep the earlier candidate, and the a end before the b end.
bool nearer_end(const Vector2& x, const Vec2& p, double& best, bool& flip) {
  const double da = (x.a - p).squaredNorm(), db = (x.b - p).squaredNorm();
  const bool better = da < best || db < best;
  if (da < best) best = da, flip = false;
  if (db < best) best = db, flip = true;
  return better;
}
}  // namespace

// Greedy nearest end, brute force: O(n^2).
void order_greedy_reference(std::vector<Vector2>& v, Vec2& start) {
  const std::size_t n = v.size();
  std::vector<char> done(n, 0);
  std::vector<Vector2> out;
  out.reserve(n);
  Vec2 p = start;
  for (std::size_t step = 0; step < n; ++step) {
    double best = std::numeric_limits<double>::infinity();
    std::size_t bi = 0;
    bool flip = false;
    for (std::size_t i = 0; i < n; ++i) {
      if (!done[i] && nearer_end(v[i], p, best, flip)) bi = i;
    }
    done[bi] = 1;
    Vector2 w = v[bi];
    if (flip) std::swap(w.a, w.b);
    p = w.b;
    out.push_back(w);
  }
  v = std::move(out);
  start = p;
}

namespace {

// The same greedy choice for vectors on horizontal lines (a.y == b.y, as hatching makes them): the lines
// are searched outward from the laser and the search stops once the line distance alone exceeds the best
// end found, so a step costs the few vectors of the nearby lines instead of all of them.
bool order_greedy_on_lines(std::vector<Vector2>& v, Vec2& start) {
  for (const auto& x : v)
    if (x.a.y() != x.b.y()) return false;
  std::vector<double> ys;
  ys.reserve(v.size());
  for (const auto& x : v) ys.push_back(x.a.y());
  std::sort(ys.begin(), ys.end());
  ys.erase(std::unique(ys.begin(), ys.end()), ys.end());
  std::vector<std::vector<std::uint32_t>> lines(ys.size());
  for (std::uint32_t i = 0; i < v.size(); ++i)
    lines[std::lower_bound(ys.begin(), ys.end(), v[i].a.y()) - ys.begin()].push_back(i);
  std::set<std::size_t> alive;
  for (std::size_t l = 0; l < lines.size(); ++l) alive.insert(alive.end(), l);
  std::vector<Vector2> out;
  out.reserve(v.size());
  Vec2 p = start;
  for (std::size_t step = 0; step < v.size(); ++step) {
    double best = std::numeric_limits<double>::infinity();
    std::size_t bl = 0, bk = 0;
    bool flip = false;
    auto consider = [&](std::size_t l) {
      for (std::size_t k = 0; k < lines[l].size(); ++k)
        if (nearer_end(v[lines[l][k]], p, best, flip)) bl = l, bk = k;
    };
    const auto first_above = static_cast<std::size_t>(std::lower_bound(ys.begin(), ys.end(), p.y()) - ys.begin());
    auto up = alive.lower_bound(first_above);
    auto down = up;
    bool go_up = up != alive.end(), go_down = down != alive.begin();
    while (go_up || go_down) {
      if (go_up) {
        const double dy = ys[*up] - p.y();
        if (dy * dy >= best) {
          go_up = false;
        } else {
          consider(*up);
          go_up = ++up != alive.end();
        }
      }
      if (go_down) {
        const auto it = std::prev(down);
        const double dy = p.y() - ys[*it];
        if (dy * dy >= best) {
          go_down = false;
        } else {
          consider(*it);
          down = it;
          go_down = down != alive.begin();
        }
      }
    }
    Vector2 w = v[lines[bl][bk]];
    lines[bl][bk] = lines[bl].back();
    lines[bl].pop_back();
    if (lines[bl].empty()) alive.erase(bl);
    if (flip) std::swap(w.a, w.b);
    p = w.b;
    out.push_back(w);
  }
  v = std::move(out);
  start = p;
  return true;
}

}  // namespace

void order_greedy(std::vector<Vector2>& v, Vec2& start) {
  if (v.size() < 256) {  // brute force is cheaper than the line index for a few vectors
    order_greedy_reference(v, start);
    return;
  }
  if (order_greedy_on_lines(v, start)) return;
  bool vertical = true;
  for (const auto& x : v) vertical = vertical && x.a.x() == x.b.x();
  if (vertical) {  // the same on the mirrored vectors
    auto swap_xy = [](Vec2& q) { q = Vec2(q.y(), q.x()); };
    for (auto& x : v) {
      swap_xy(x.a);
      swap_xy(x.b);
    }
    swap_xy(start);
    order_greedy_on_lines(v, start);
    for (auto& x : v) {
      swap_xy(x.a);
      swap_xy(x.b);
    }
    swap_xy(start);
    return;
  }
  order_greedy_reference(v, start);
}

namespace {

Vec2 rotate(const Vec2& p, double c, double s) {
  return {c * p.x() - s * p.y(), s * p.x() + c * p.y()};
}

std::vector<Ring> rotated_rings(const std::vector<Polygon>& polygons, double angle) {
  const double c = std::cos(-angle), s = std::sin(-angle);
  std::vector<Ring> rings;
  for (const Ring* r : rings_of(polygons)) {
    Ring q;
    q.reserve(r->size());
    for (const auto& p : *r) q.push_back(rotate(p, c, s));
    rings.push_back(std::move(q));
  }
  return rings;
}

// Vectors along x in the rotated frame inside the window [x0, x1) x [y0, y1) (unbounded by default),
// extended by half the overlap beyond x0 and x1 where the shape goes on: neighbouring stripes/islands
// then overlap by `overlap` along the hatch direction. A vector whose part inside the window is empty is
// dropped, so no block is made of overlap alone.
struct Window {
  double x0 = -std::numeric_limits<double>::infinity(), x1 = std::numeric_limits<double>::infinity();
  double y0 = -std::numeric_limits<double>::infinity(), y1 = std::numeric_limits<double>::infinity();
  double overlap = 0.0;
};

void clip_lines(const std::vector<ScanLine>& lines, const Window& w, double min_length, bool swap_xy,
                std::vector<Vector2>& out) {
  for (const auto& l : lines) {
    if (l.y < w.y0 || l.y >= w.y1) continue;
    for (const auto& [xa, xb] : l.intervals) {
      if (std::min(xb, w.x1) - std::max(xa, w.x0) <= 1e-12) continue;
      const double a = std::max(xa, w.x0 - 0.5 * w.overlap), b = std::min(xb, w.x1 + 0.5 * w.overlap);
      if (b - a <= min_length) continue;
      if (swap_xy)
        out.push_back({Vec2(l.y, a), Vec2(l.y, b)});
      else
        out.push_back({Vec2(a, l.y), Vec2(b, l.y)});
    }
  }
}

}  // namespace

std::vector<HatchBlock> hatch(const std::vector<Polygon>& polygons, const HatchOptions& o, int layer, Vec2& start) {
  if (!(o.spacing > 0.0)) throw UsageError("hatch spacing must be positive");
  std::vector<HatchBlock> blocks;
  if (polygons.empty()) return blocks;
  const double theta = layer_angle(o, layer);
  const double c = std::cos(theta), s = std::sin(theta);
  const std::vector<Ring> rings = rotated_rings(polygons, theta);
  const std::vector<ScanLine> lines = scan_lines(rings, o.spacing);
  Vec2 p = rotate(start, c, -s);  // start in the rotated frame
  Vec2 lo = Vec2::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const auto& r : rings)
    for (const auto& q : r) {
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    }

  if (o.strategy == Strategy::meander) {
    HatchBlock b;
    clip_lines(lines, {}, o.min_length, false, b.vectors);
    // zig-zag: alternate line directions, then greedy from the start
    for (std::size_t i = 0; i < b.vectors.size(); ++i) {
      const long j = std::lround(b.vectors[i].a.y() / o.spacing - 0.5);
      if (j % 2) std::swap(b.vectors[i].a, b.vectors[i].b);
    }
    order_greedy(b.vectors, p);
    blocks.push_back(std::move(b));
  } else if (o.strategy == Strategy::stripes) {
    if (!(o.stripe_width > 0.0)) throw UsageError("stripe width must be positive");
    const double w = o.stripe_width, ov = o.stripe_overlap;
    const long i0 = static_cast<long>(std::floor(lo.x() / w)), i1 = static_cast<long>(std::floor(hi.x() / w));
    for (long i = i0; i <= i1; ++i) {
      HatchBlock b;
      Window win;
      win.x0 = i * w;
      win.x1 = (i + 1) * w;
      win.overlap = ov;
      clip_lines(lines, win, o.min_length, false, b.vectors);
      if (b.vectors.empty()) continue;
      order_greedy(b.vectors, p);
      blocks.push_back(std::move(b));
    }
  } else {
    if (!(o.island_size > 0.0)) throw UsageError("island size must be positive");
    const double a = o.island_size, ov = o.island_overlap;
    const double shift = std::fmod(layer * o.island_shift, a);
    // lines across x for even islands, across y (the mirrored rings' scanlines) for odd ones
    std::vector<Ring> mirrored = rings;
    for (auto& r : mirrored)
      for (auto& q : r) q = Vec2(q.y(), q.x());
    const std::vector<ScanLine> lines_y = scan_lines(mirrored, o.spacing);
    const long i0 = static_cast<long>(std::floor((lo.x() - shift) / a)),
               i1 = static_cast<long>(std::floor((hi.x() - shift) / a));
    const long k0 = static_cast<long>(std::floor((lo.y() - shift) / a)),
               k1 = static_cast<long>(std::floor((hi.y() - shift) / a));
    struct Island {
      Vec2 centre;
      HatchBlock block;
    };
    std::vector<Island> islands;
    for (long k = k0; k <= k1; ++k)
      for (long i = i0; i <= i1; ++i) {
        Island is;
        Window win;
        win.x0 = shift + i * a;
        win.x1 = shift + (i + 1) * a;
        win.y0 = shift + k * a;
        win.y1 = shift + (k + 1) * a;
        win.overlap = ov;
        if ((i + k) % 2 == 0) {
          clip_lines(lines, win, o.min_length, false, is.block.vectors);
        } else {
          Window m{win.y0, win.y1, win.x0, win.x1, ov};
          clip_lines(lines_y, m, o.min_length, true, is.block.vectors);
        }
        if (is.block.vectors.empty()) continue;
        is.centre = Vec2(0.5 * (win.x0 + win.x1), 0.5 * (win.y0 + win.y1));
        islands.push_back(std::move(is));
      }
    // islands by greedy nearest centre, vectors inside each by greedy nearest end
    std::vector<char> done(islands.size(), 0);
    for (std::size_t step = 0; step < islands.size(); ++step) {
      std::size_t best = 0;
      double bd = std::numeric_limits<double>::infinity();
      for (std::size_t i = 0; i < islands.size(); ++i)
        if (!done[i] && (islands[i].centre - p).squaredNorm() < bd) {
          bd = (islands[i].centre - p).squaredNorm();
          best = i;
        }
      done[best] = 1;
      order_greedy(islands[best].block.vectors, p);
      blocks.push_back(std::move(islands[best].block));
    }
  }
  for (auto& b : blocks)
    for (auto& v : b.vectors) {
      v.a = rotate(v.a, c, s);
      v.b = rotate(v.b, c, s);
    }
  start = rotate(p, c, s);
  return blocks;
}

std::vector<Ring> contour_rings(const std::vector<Polygon>& slice, const ContourOptions& o, Vec2& start) {
  std::vector<Ring> rings;
  for (int pass = 0; pass < o.passes; ++pass) {
    const auto polys = offset_polygons(slice, o.beam_offset + pass * o.spacing);
    std::vector<Ring> these;
    for (const Ring* r : rings_of(polys)) these.push_back(*r);
    // greedy: the ring with the vertex nearest to the laser next, started at that vertex
    std::vector<char> done(these.size(), 0);
    for (std::size_t step = 0; step < these.size(); ++step) {
      std::size_t best = 0, bv = 0;
      double bd = std::numeric_limits<double>::infinity();
      for (std::size_t i = 0; i < these.size(); ++i) {
        if (done[i]) continue;
        for (std::size_t k = 0; k < these[i].size(); ++k) {
          const double d = (these[i][k] - start).squaredNorm();
          if (d < bd) {
            bd = d;
            best = i;
            bv = k;
          }
        }
      }
      done[best] = 1;
      Ring r = these[best];
      std::rotate(r.begin(), r.begin() + static_cast<std::ptrdiff_t>(bv), r.end());
      start = r.front();
      rings.push_back(std::move(r));
    }
  }
  return rings;
}

std::vector<Polygon> hatch_region(const std::vector<Polygon>& slice, const ContourOptions& o) {
  return offset_polygons(slice, o.beam_offset + std::max(o.passes, 0) * o.spacing);
}

}  // namespace lpbf::geometry
