// Secure unless told otherwise (common/dds/profile.h): which DDS profiles count as
// loopback-only or secured, and a process refused under any other without --insecure.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <map>
#include <tuple>
#include <utility>

#include "common/dds/dds.h"
#include "common/dds/profile.h"
#include "common/file_util.h"
#include "tests/common/dds/dds_test_util.h"

namespace mixture {
namespace {

const std::string kSource = MIXTURE_SOURCE_DIR;

TEST(Profile, TheShippedLoopbackProfileIsLoopbackOnly) {
  const dds::ProfileFacts f = dds::InspectProfile("file://" + kSource + "/deploy/cyclonedds.xml");
  EXPECT_TRUE(f.loopback_only);
  EXPECT_FALSE(f.secured);
  EXPECT_EQ(f.interfaces, "lo");
}

TEST(Profile, TheMultihostProfileIsNotAndItsInterfaceIsNamed) {
  setenv("MIXTURE_DDS_INTERFACE", "eth7", 1);
  dds::ProfileFacts f = dds::InspectProfile("file://" + kSource + "/deploy/cyclonedds-multihost.xml");
  EXPECT_FALSE(f.loopback_only);
  EXPECT_EQ(f.interfaces, "eth7");
  setenv("MIXTURE_DDS_INTERFACE", "lo", 1);  // the multi-host profile pinned to lo is loopback
  f = dds::InspectProfile("file://" + kSource + "/deploy/cyclonedds-multihost.xml");
  EXPECT_TRUE(f.loopback_only);
  unsetenv("MIXTURE_DDS_INTERFACE");
}

TEST(Profile, NoProfileAnUnreadableOneOrOneWithoutInterfacesIsNotLoopbackOnly) {
  EXPECT_FALSE(dds::InspectProfile("").loopback_only);
  EXPECT_FALSE(dds::InspectProfile("file:///nonexistent/cyclonedds.xml").loopback_only);
  EXPECT_FALSE(dds::InspectProfile("<Tracing><Verbosity>none</Verbosity></Tracing>").loopback_only);
  // Loopback file plus an inline fragment naming another interface: not loopback-only.
  EXPECT_FALSE(dds::InspectProfile("file://" + kSource + "/deploy/cyclonedds.xml,"
                                   "<General><Interfaces><NetworkInterface address=\"10.1.2.3\"/></Interfaces></General>")
                   .loopback_only);
  EXPECT_TRUE(dds::InspectProfile("<General><Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces></General>")
                  .loopback_only);
}

TEST(Profile, ASecurityFragmentCountsAsSecured) {
  const std::string dir = testing::TempDir("profile");
  ASSERT_TRUE(WriteFileAtomically(dir + "/learner.xml", "<CycloneDDS><Domain><Security><Authentication/>"
                                                        "</Security></Domain></CycloneDDS>").ok());
  setenv("MIXTURE_DDS_INTERFACE", "eth7", 1);
  const dds::ProfileFacts f = dds::InspectProfile("file://" + kSource + "/deploy/cyclonedds-multihost.xml,file://" +
                                                  dir + "/learner.xml");
  EXPECT_FALSE(f.loopback_only);
  EXPECT_TRUE(f.secured);
  unsetenv("MIXTURE_DDS_INTERFACE");
}

TEST(Profile, WithoutAProfileTheShippedLoopbackOneIsUsed) {
  const dds::ProfileFacts f = dds::InspectProfile(dds::kLoopbackProfileXml);
  EXPECT_TRUE(f.loopback_only) << dds::kLoopbackProfileXml;
  EXPECT_EQ(f.interfaces, "lo");
  const char* saved = std::getenv("CYCLONEDDS_URI");
  const std::string keep = saved ? saved : "";
  unsetenv("CYCLONEDDS_URI");
  ASSERT_TRUE(dds::CheckProfile().ok());
  ASSERT_NE(std::getenv("CYCLONEDDS_URI"), nullptr);
  EXPECT_EQ(std::string(std::getenv("CYCLONEDDS_URI")), dds::kLoopbackProfileXml) << "children inherit it";
  if (!keep.empty()) setenv("CYCLONEDDS_URI", keep.c_str(), 1);
}

// Every role (and train) under a profile naming another interface: refused with one line naming
// both ways out, before any participant exists (so no DDS traffic at all); with --insecure the
// check is passed and Cyclone itself is asked (here it fails: the interface does not exist).
TEST(Profile, EveryRoleRefusesANonLoopbackProfileWithoutSecureOrInsecure) {
  const std::string env = "env -u MIXTURE_DDS_INSECURE MIXTURE_DDS_INTERFACE=mxnone0 CYCLONEDDS_URI=file://" + kSource +
                          "/deploy/cyclonedds-multihost.xml ";
  const std::string preset = " --preset pp_easy --method mixture";
  const std::string dir = testing::TempDir("profile-dir");
  const std::map<std::string, std::string> roles = {
      {"replay", preset}, {"actor", preset}, {"top", " --once"}, {"learner", preset + " --dir " + dir},
      {"train", preset + " --out " + dir + "/train"}};
  for (const auto& [role, args] : roles) {
    const std::string out = testing::TempDir("profile-role") + "/out.txt";
    auto run = [&](const std::string& extra) {
      const std::string cmd = env + std::string(MIXTURE_BIN) + " " + role + " --run-id profile-test" + args + extra +
                              " > " + out + " 2>&1";
      const int rc = std::system(cmd.c_str());
      auto read = ReadFile(out);
      return std::make_pair(rc, read.ok() ? *read : std::string());
    };
    auto [rc, text] = run("");
    EXPECT_NE(rc, 0) << role << ": " << text;
    EXPECT_NE(text.find("is not loopback-only (interfaces: mxnone0) and not secured: give --secure DIR"),
              std::string::npos) << role << ": " << text;
    EXPECT_NE(text.find("--insecure"), std::string::npos) << role << ": " << text;
    if (role == "train") EXPECT_FALSE(std::filesystem::exists(dir + "/train")) << "refused before writing anything";
    if (role == "top") {
      std::tie(rc, text) = run(" --insecure");
      EXPECT_NE(rc, 0) << text;
      EXPECT_EQ(text.find("not loopback-only"), std::string::npos) << "--insecure passes the check: " << text;
    }
  }
}

}  // namespace
}  // namespace mixture
