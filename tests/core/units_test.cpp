// Quantities with units: every dimension the tools take, SI conversion, and refusal of wrong dimensions.
#include <gtest/gtest.h>

#include <numbers>

#include "core/error.hpp"
#include "core/units.hpp"

using namespace lpbf::units;

namespace {
void expect_si(const char* text, Dimension d, double si) {
  EXPECT_NEAR(parse_as(text, d, "--x"), si, 1e-12 * std::abs(si)) << text;
}
}  // namespace

TEST(Units, PowerInWattsKilowattsAndBare) {
  expect_si("45W", power, 45.0);
  expect_si("0.045kW", power, 45.0);
  expect_si("45", power, 45.0);
  expect_si("2.5MW", power, 2.5e6);
}

TEST(Units, SpeedInMetresPerSecondMillimetresPerSecondAndPerMinute) {
  expect_si("0.12m/s", speed, 0.12);
  expect_si("120mm/s", speed, 0.12);
  expect_si("7200mm/min", speed, 0.12);
  expect_si("1", speed, 1.0);
}

TEST(Units, LengthsFromMicrometresToMillimetres) {
  expect_si("60um", length, 60e-6);
  expect_si("60\u00b5m", length, 60e-6);
  expect_si("0.1mm", length, 1e-4);
  expect_si("2cm", length, 0.02);
  expect_si("3e-3", length, 3e-3);
}

TEST(Units, TemperatureTimePressureSpecificEnergy) {
  expect_si("303K", temperature, 303.0);
  expect_si("50us", duration, 50e-6);
  expect_si("1.2ms", duration, 1.2e-3);
  expect_si("2min", duration, 120.0);
  expect_si("200GPa", pressure, 200e9);
  expect_si("2.68e5J/kg", specific_energy, 2.68e5);
  expect_si("268kJ/kg", specific_energy, 2.68e5);
}

TEST(Units, DerivedAndInverseUnits) {
  expect_si("60/mm", inverse_length, 6e4);
  expect_si("16.2W/m/K", thermal_conductivity, 16.2);
  expect_si("500J/kg/K", specific_heat, 500.0);
  expect_si("7.9g/cm^3", density, 7900.0);
  expect_si("10W/m^2/K", heat_transfer_coefficient, 10.0);
  expect_si("9.81m/s^2", acceleration, 9.81);
  expect_si("1.6e-5/K", inverse_temperature, 1.6e-5);
}

TEST(Units, AnglesInDegreesAndRadians) {
  expect_si("67deg", angle, 67.0 * std::numbers::pi / 180.0);
  expect_si("1.5rad", angle, 1.5);
}

TEST(Units, WrongDimensionIsAUsageErrorNamingTheOption) {
  try {
    parse_as("45m/s", power, "--power");
    FAIL() << "no error";
  } catch (const lpbf::UsageError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("--power"), std::string::npos) << message;
    EXPECT_NE(message.find("m/s"), std::string::npos) << message;
    EXPECT_NE(message.find("expected W"), std::string::npos) << message;
  }
  EXPECT_THROW(parse_as("5mm", angle, "--rotation"), lpbf::UsageError);
  EXPECT_THROW(parse_as("3K", length, "--x"), lpbf::UsageError);
}

TEST(Units, MalformedValuesAreRefused) {
  EXPECT_THROW(parse("W45"), lpbf::UsageError);
  EXPECT_THROW(parse(""), lpbf::UsageError);
  EXPECT_THROW(parse("45 furlongs"), lpbf::UsageError);
  EXPECT_THROW(parse("1mm//s"), lpbf::UsageError);
  EXPECT_THROW(parse("nan"), lpbf::UsageError);
}

// Found by fuzzing (bench/fuzz.sh; tests/fuzz/regressions/units): values and exponents out of range are refused,
// not returned as infinity or zero, and an exponent never wraps round Dimension's int8 ("m^256" is not a number).
TEST(Units, OutOfRangeValuesAndExponentsAreRefused) {
  EXPECT_THROW(parse("7min^626"), lpbf::UsageError);
  EXPECT_THROW(parse("1m^256"), lpbf::UsageError);
  EXPECT_THROW(parse("1W^1000000000"), lpbf::UsageError);
  EXPECT_THROW(parse("1m^50*m^50"), lpbf::UsageError);
  EXPECT_THROW(parse("1Gm^40"), lpbf::UsageError);    // factor overflows: 1e360
  EXPECT_THROW(parse("1e308GW"), lpbf::UsageError);
  EXPECT_THROW(parse("1nm^99/s"), lpbf::UsageError);  // factor underflows to 0
  EXPECT_DOUBLE_EQ(parse("2m^3").value, 2.0);
  EXPECT_EQ(parse("1m^99").dimension.m, 99);
}

TEST(Units, ListsOfQuantities) {
  auto v = parse_list_as("1mm,0.5mm,200um", length, "--extent");
  ASSERT_EQ(v.size(), 3u);
  EXPECT_DOUBLE_EQ(v[0], 1e-3);
  EXPECT_DOUBLE_EQ(v[1], 5e-4);
  EXPECT_DOUBLE_EQ(v[2], 2e-4);
  EXPECT_THROW(parse_list_as("1mm,2K", length, "--extent"), lpbf::UsageError);
}

TEST(Units, SiUnitNames) {
  EXPECT_EQ(si_unit(power), "W");
  EXPECT_EQ(si_unit(speed), "m/s");
  EXPECT_EQ(si_unit(thermal_conductivity), "W/(m K)");
  EXPECT_EQ(format_si(45.0, power), "45W");
}
