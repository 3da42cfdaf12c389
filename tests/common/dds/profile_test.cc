// Secure unless told otherwise (common/dds/profile.h): which DDS profiles count as
// loopback-only or secured, and a process refused under any other without --insecure.
#include <gtest/gtest.h>

#include <cstdlib>
#include <map>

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

TEST(Profile, AParticipantIsRefusedWithoutAProfileAndEveryRoleSaysWhy) {
  const char* saved = std::getenv("CYCLONEDDS_URI");
  const std::string keep = saved ? saved : "";
  unsetenv("CYCLONEDDS_URI");
  unsetenv("MIXTURE_DDS_INSECURE");
  auto p = dds::Participant::Create(-1, "mixture.profile-test");
  ASSERT_FALSE(p.ok()) << "joined the LAN's default profile";
  EXPECT_NE(p.status().message().find("CYCLONEDDS_URI is unset"), std::string::npos) << p.status().message();
  EXPECT_NE(p.status().message().find("--secure DIR"), std::string::npos);
  EXPECT_NE(p.status().message().find("--insecure"), std::string::npos);
  // The binary's roles, each refused with that line and a non-zero status (no DDS traffic:
  // the check comes before the participant).
  const std::string preset = " --preset pp_easy --method mixture";
  const std::map<std::string, std::string> roles = {
      {"replay", preset}, {"actor", preset}, {"top", " --once"},
      {"learner", preset + " --dir " + testing::TempDir("profile-dir")}};
  for (const auto& [role, args] : roles) {
    const std::string out = testing::TempDir("profile-role") + "/out.txt";
    const std::string cmd = "env -u CYCLONEDDS_URI -u MIXTURE_DDS_INSECURE " + std::string(MIXTURE_BIN) + " " + role +
                            " --run-id profile-test" + args + " > " + out + " 2>&1";
    const int rc = std::system(cmd.c_str());
    auto read = ReadFile(out);
    const std::string text = read.ok() ? *read : "";
    EXPECT_NE(rc, 0) << role << ": " << text;
    EXPECT_NE(text.find("not secured: give --secure DIR"), std::string::npos) << role << ": " << text;
  }
  if (!keep.empty()) setenv("CYCLONEDDS_URI", keep.c_str(), 1);
}

}  // namespace
}  // namespace mixture
