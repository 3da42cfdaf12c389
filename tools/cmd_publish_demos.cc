// `mixture publish-demos`: a demo file's episodes as live Demonstration samples to a run.
#include <cstdio>
#include <memory>
#include <string>

#include "common/dds/messages.h"
#include "envs/demos/demo_io.h"
#include "tools/commands.h"
#include "tools/run_flags.h"

namespace mixture::tools {
namespace {

struct PublishFlags {
  RunFlags run;
  std::string file;
  int source_id = 0;
  double wait = 30;
};

// Publishes a demo file's episodes on the Demonstration topic (transient-local: a replay
// that joins later still gets them while this process lives; it waits for one reader, then
// for the readers' acknowledgements).
Status RunPublishDemos(const PublishFlags& f) {
  ASSIGN_OR_RETURN(dds::RunAddress run, Address(f.run));
  if (f.source_id < 0) return InvalidArgumentError("--source-id must be >= 0");
  RETURN_IF_ERROR(JoinSecurely(f.run.secure_dir, "demos", run.run_id, run.domain));
  ASSIGN_OR_RETURN(envs::Demonstrations demos, envs::ReadDemoFile(f.file, nullptr));
  ASSIGN_OR_RETURN(auto p, dds::Participant::Create(run.domain, dds::RunPartition(run.run_id)));
  ASSIGN_OR_RETURN(auto writer, dds::Writer<mixture_msg_Demonstration>::Create(*p));
  Status matched = writer.WaitForReaders(1, static_cast<int64_t>(f.wait * 1e9));
  if (!matched.ok()) return UnavailableError("no replay of run " + run.run_id + " within --wait");
  for (size_t i = 0; i < demos.episodes.size(); ++i) {
    mixture_msg_Demonstration m;
    dds::ToMessage(demos.episodes[i], f.source_id, static_cast<int64_t>(i), demos.header, &m);
    RETURN_IF_ERROR(writer.Write(m));
  }
  // The replay has every episode once it acknowledged them; then the participant may go.
  Status acked = writer.WaitForAcks(static_cast<int64_t>(f.wait * 1e9));
  if (!acked.ok()) {
    return UnavailableError("the replay of run " + run.run_id +
                            " did not acknowledge the episodes within --wait");
  }
  std::printf("published %zu demonstration episodes of %s to run %s\n", demos.episodes.size(),
              f.file.c_str(), run.run_id.c_str());
  return Status::Ok();
}

}  // namespace

void RegisterPublishDemosCommand(CLI::App& app, Status* result) {
  auto dp = std::make_shared<PublishFlags>();
  auto* publish = app.add_subcommand("publish-demos", "send a demo file's episodes to a run's replay (live Demonstration samples)");
  AddRunFlags(publish, &dp->run);
  publish->add_option("--file", dp->file, "demonstration file")->required();
  publish->add_option("--source-id", dp->source_id,
                      "id of this demonstration source: episode i is \"ID:i\", and the replay keeps each "
                      "once (give every file its own id)")->capture_default_str();
  publish->add_option("--wait", dp->wait, "seconds to wait for the replay")->capture_default_str();
  AddSecureFlag(publish, &dp->run.secure_dir, "demos");
  publish->callback([dp, result] { *result = RunPublishDemos(*dp); });

}

}  // namespace mixture::tools
