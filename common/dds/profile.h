// Secure unless told otherwise (docs/security.md, "Loopback or secured"): a process of mixture
// joins DDS only under a loopback-only profile, with DDS Security, or when told --insecure.
// Without CYCLONEDDS_URI Cyclone DDS would take every interface and multicast discovery, which
// puts a run on the LAN, unsecured: a process then uses the shipped loopback profile
// (deploy/cyclonedds.xml, compiled in) instead; a profile naming another interface is refused.
#pragma once

#include <string>

#include "common/status.h"

namespace mixture::dds {

struct ProfileFacts {
  bool loopback_only = false;  // every NetworkInterface named is loopback (lo, 127.x, ::1)
  bool secured = false;        // a <Security> section is configured
  std::string interfaces;      // what was named ("lo", "eth0", "" when none)
};

// What the Cyclone DDS configuration `uri` (CYCLONEDDS_URI's text: a comma-separated list of
// file:// paths and inline XML; ${VAR} expanded from the environment) says. A file that cannot
// be read counts as not loopback-only.
ProfileFacts InspectProfile(const std::string& uri);

// --insecure (or MIXTURE_DDS_INSECURE=1): this process may join a non-loopback profile
// without DDS Security.
void AllowInsecureProfile();

// The shipped loopback profile, inline (deploy/cyclonedds.xml without its comments).
extern const char kLoopbackProfileXml[];

// With CYCLONEDDS_URI unset, sets it to kLoopbackProfileXml (children inherit it). Then OK when
// the profile is loopback-only or secured, or when insecure use was allowed; else one line
// naming the profile and the two ways out. Called before every participant is created
// (Participant::Create).
Status CheckProfile();

}  // namespace mixture::dds
