#include "core/units.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <numbers>
#include <sstream>

#include "core/error.hpp"

namespace lpbf::units {
namespace {

struct Unit {
  std::string_view symbol;
  double factor;  // to SI
  Dimension dimension;
};

constexpr std::array<Unit, 13> named_units{{
    {"m", 1.0, length},
    {"g", 1e-3, mass},
    {"s", 1.0, duration},
    {"K", 1.0, temperature},
    {"W", 1.0, power},
    {"J", 1.0, energy},
    {"N", 1.0, {1, 1, -2, 0, 0}},
    {"Pa", 1.0, pressure},
    {"Hz", 1.0, {0, 0, -1, 0, 0}},
    {"min", 60.0, duration},
    {"h", 3600.0, duration},
    {"rad", 1.0, angle},
    {"deg", std::numbers::pi / 180.0, angle},
}};

struct Prefix {
  std::string_view symbol;
  double factor;
};

constexpr std::array<Prefix, 8> prefixes{{
    {"G", 1e9}, {"M", 1e6}, {"k", 1e3}, {"c", 1e-2}, {"m", 1e-3}, {"u", 1e-6}, {"\u00b5", 1e-6}, {"n", 1e-9}}};

// Exponents are kept within +-99 (far beyond any physical unit), so they fit Dimension's int8 and "m^256" is
// refused rather than wrapped round to a dimensionless number.
constexpr int max_exponent = 99;

std::int8_t exponent(int e, std::string_view whole) {
  if (e < -max_exponent || e > max_exponent)
    throw UsageError("unit exponent out of range in '" + std::string(whole) + "'");
  return static_cast<std::int8_t>(e);
}

Dimension scaled(Dimension d, int p, std::string_view whole) {
  return {exponent(d.m * p, whole), exponent(d.kg * p, whole), exponent(d.s * p, whole), exponent(d.K * p, whole),
          exponent(d.rad * p, whole)};
}

Dimension plus(Dimension a, Dimension b, std::string_view whole) {
  return {exponent(a.m + b.m, whole), exponent(a.kg + b.kg, whole), exponent(a.s + b.s, whole),
          exponent(a.K + b.K, whole), exponent(a.rad + b.rad, whole)};
}

const Unit* find_named(std::string_view symbol) {
  for (const auto& u : named_units)
    if (u.symbol == symbol) return &u;
  return nullptr;
}

// One factor of a unit expression: "mm", "m^2", "m2", "kg", "min". Returns factor and dimension.
Quantity parse_term(std::string_view term, std::string_view whole) {
  int power = 1;
  auto caret = term.find('^');
  std::string_view symbol = term;
  if (caret != std::string_view::npos) {
    symbol = term.substr(0, caret);
    auto digits = term.substr(caret + 1);
    auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), power);
    if (ec != std::errc{} || ptr != digits.data() + digits.size())
      throw UsageError("bad exponent in unit '" + std::string(whole) + "'");
    if (power < -max_exponent || power > max_exponent)
      throw UsageError("unit exponent out of range in '" + std::string(whole) + "'");
  } else if (!term.empty() && (term.back() == '2' || term.back() == '3')) {
    power = term.back() - '0';
    symbol = term.substr(0, term.size() - 1);
  }
  if (symbol.empty()) throw UsageError("empty unit in '" + std::string(whole) + "'");
  double factor = 0.0;
  Dimension dim;
  if (const Unit* u = find_named(symbol)) {
    factor = u->factor;
    dim = u->dimension;
  } else {
    bool found = false;
    for (const auto& p : prefixes) {
      if (symbol.starts_with(p.symbol)) {
        if (const Unit* u = find_named(symbol.substr(p.symbol.size()))) {
          factor = p.factor * u->factor;
          dim = u->dimension;
          found = true;
          break;
        }
      }
    }
    if (!found) throw UsageError("unknown unit '" + std::string(symbol) + "' in '" + std::string(whole) + "'");
  }
  return {std::pow(factor, power), scaled(dim, power, whole)};
}

Quantity parse_unit(std::string_view unit) {
  Quantity total{1.0, dimensionless};
  if (unit.empty()) return total;
  int sign = 1;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= unit.size(); ++i) {
    if (i == unit.size() || unit[i] == '/' || unit[i] == '*') {
      auto term = unit.substr(start, i - start);
      if (!term.empty() && term != "1") {
        auto q = parse_term(term, unit);
        total.value *= sign > 0 ? q.value : 1.0 / q.value;
        total.dimension = plus(total.dimension, scaled(q.dimension, sign, unit), unit);
      } else if (term.empty() && i != 0) {
        throw UsageError("malformed unit '" + std::string(unit) + "'");
      }
      if (i < unit.size()) sign = unit[i] == '/' ? -1 : 1;
      start = i + 1;
    }
  }
  return total;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

}  // namespace

Quantity parse(std::string_view text) {
  text = trim(text);
  if (text.empty()) throw UsageError("empty value");
  const char* begin = text.data();
  const char* end = begin + text.size();
  if (*begin == '+') ++begin;
  double number = 0.0;
  auto [ptr, ec] = std::from_chars(begin, end, number);
  if (ec != std::errc{}) throw UsageError("'" + std::string(text) + "' is not a number with a unit");
  if (!std::isfinite(number)) throw UsageError("'" + std::string(text) + "' is not finite");
  auto unit = trim(std::string_view(ptr, static_cast<std::size_t>(end - ptr)));
  auto u = parse_unit(unit);
  // "1mm^-99" overflows the conversion factor, "1nm^99" underflows it to 0; "1e308GW" overflows the value.
  if (!std::isfinite(u.value) || u.value == 0.0)
    throw UsageError("unit '" + std::string(unit) + "' is out of range");
  if (!std::isfinite(number * u.value)) throw UsageError("'" + std::string(text) + "' is out of range");
  return {number * u.value, u.dimension, unit.empty()};
}

double parse_as(std::string_view text, Dimension expected, std::string_view what) {
  Quantity q;
  try {
    q = parse(text);
  } catch (const UsageError& e) {
    throw UsageError(std::string(what) + ": " + e.what());
  }
  if (!q.bare && !(q.dimension == expected))
    throw UsageError(std::string(what) + ": '" + std::string(trim(text)) + "' is a " + si_unit(q.dimension) +
                     " quantity, expected " + si_unit(expected));
  return q.value;
}

std::vector<double> parse_list_as(std::string_view text, Dimension expected, std::string_view what) {
  std::vector<double> values;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= text.size(); ++i) {
    if (i == text.size() || text[i] == ',') {
      values.push_back(parse_as(text.substr(start, i - start), expected, what));
      start = i + 1;
    }
  }
  return values;
}

std::string si_unit(Dimension d) {
  for (const auto& u : named_units)
    if (u.factor == 1.0 && u.dimension == d && u.symbol != "Hz") return std::string(u.symbol);
  struct Named {
    Dimension d;
    const char* name;
  };
  static const Named derived[] = {
      {speed, "m/s"},
      {acceleration, "m/s^2"},
      {area, "m^2"},
      {inverse_length, "1/m"},
      {density, "kg/m^3"},
      {specific_energy, "J/kg"},
      {specific_heat, "J/(kg K)"},
      {thermal_conductivity, "W/(m K)"},
      {heat_transfer_coefficient, "W/(m^2 K)"},
      {inverse_temperature, "1/K"},
      {mass, "kg"},
      {dimensionless, "1 (dimensionless)"},
  };
  for (const auto& n : derived)
    if (n.d == d) return n.name;
  std::ostringstream out;
  const std::pair<const char*, int> parts[] = {{"m", d.m}, {"kg", d.kg}, {"s", d.s}, {"K", d.K}, {"rad", d.rad}};
  bool first = true;
  for (auto [name, p] : parts) {
    if (p == 0) continue;
    if (!first) out << ' ';
    out << name;
    if (p != 1) out << '^' << p;
    first = false;
  }
  return out.str();
}

std::string format_si(double value, Dimension d) {
  std::ostringstream out;
  out.precision(6);
  out << value;
  if (!(d == dimensionless)) out << si_unit(d);
  return out.str();
}

}  // namespace lpbf::units
