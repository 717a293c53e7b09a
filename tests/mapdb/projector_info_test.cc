// Tests of the map_projector_info.yaml reader (mapdb/src/projector_info.cc):
// Autoware's four projector types, and errors that name file, line and field.
#include "lanercnn/mapdb/projector_info.h"

#include <cstdio>
#include <utility>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace lanercnn::mapdb {
namespace {

using ::testing::HasSubstr;

TEST(ProjectorInfoTest, MgrsTakesTheGridAndIgnoresAnOrigin) {
  ImportOptions o;
  o.origin_lat = 1.0;
  o.origin_lon = 2.0;
  ASSERT_TRUE(ApplyMapProjectorInfo("projector_type: MGRS\nvertical_datum: WGS84\nmgrs_grid: 54SUE\n",
                                    "map_projector_info.yaml", o)
                  .ok());
  EXPECT_EQ(o.projector, Projector::kMgrs);
  EXPECT_EQ(o.mgrs_grid, "54SUE");
  EXPECT_EQ(o.vertical_datum, "WGS84");
  EXPECT_FALSE(o.origin_lat.has_value());
}

TEST(ProjectorInfoTest, OriginProjectorsTakeMapOrigin) {
  const char* yaml =
      "# map_projector_info.yaml\nprojector_type: %s\nvertical_datum: WGS84\nmap_origin:\n"
      "  latitude: 35.6762 # [deg]\n  longitude: 139.6503 # [deg]\n  altitude: 12.5 # [m]\n";
  for (const auto& [name, p] : {std::pair{"LocalCartesian", Projector::kLocalCartesian},
                                std::pair{"LocalCartesianUTM", Projector::kUtm},
                                std::pair{"TransverseMercator", Projector::kTransverseMercator}}) {
    ImportOptions o;
    char buf[512];
    std::snprintf(buf, sizeof buf, yaml, name);
    const absl::Status s = ApplyMapProjectorInfo(buf, "m.yaml", o);
    ASSERT_TRUE(s.ok()) << name << ": " << s;
    EXPECT_EQ(o.projector, p);
    EXPECT_EQ(*o.origin_lat, 35.6762);
    EXPECT_EQ(*o.origin_lon, 139.6503);
    EXPECT_EQ(*o.origin_alt, 12.5);
  }
}

TEST(ProjectorInfoTest, ErrorsNameFileLineAndField) {
  struct Case {
    const char* yaml;
    const char* expected;
  };
  for (const Case& c : {
           Case{"projector_type: Lambert\n", "m.yaml:1: projector_type: unknown projector 'Lambert'"},
           Case{"vertical_datum: WGS84\n", "m.yaml: projector_type: missing"},
           Case{"projector_type: MGRS\n", "m.yaml: mgrs_grid: missing"},
           Case{"projector_type: LocalCartesian\n", "m.yaml: map_origin: missing"},
           Case{"projector_type: TransverseMercator\nmap_origin:\n  latitude: 35x\n  longitude: 1\n",
                "m.yaml:3: map_origin.latitude: '35x' is not a finite number"},
           Case{"projector_type: LocalCartesian\nmap_origin:\n  latitude: 35\n",
                "map_origin.longitude: missing"},
           Case{"projector_type: LocalCartesian\nmap_origin:\n  latitude: 135\n  longitude: 1\n",
                "not a geodetic point"},
           Case{"projector_type: [MGRS\n", "m.yaml:"},
           Case{"- a\n- b\n", "expected a mapping"},
           Case{"projector_type: Local\n", "not supported"},
       }) {
    ImportOptions o;
    o.mgrs_grid = "unchanged";
    const absl::Status s = ApplyMapProjectorInfo(c.yaml, "m.yaml", o);
    ASSERT_FALSE(s.ok()) << c.yaml;
    EXPECT_THAT(s.message(), HasSubstr(c.expected)) << c.yaml;
    EXPECT_EQ(o.mgrs_grid, "unchanged");  // Nothing applied on error.
  }
}

}  // namespace
}  // namespace lanercnn::mapdb
