// `mixture`: the one CLI. Subcommands: envs, demos, bench (see `mixture --help`).
#include <cstdio>
#include <exception>
#include <string>

#include <CLI/CLI.hpp>

#include "common/build_info.h"
#include "common/logging.h"
#include "tools/commands.h"

namespace {

// "mixture <subcommand>" of the command being run, for the last-resort error line.
std::string CommandName(CLI::App& app) {
  std::string name = "mixture";
  for (CLI::App* a = &app; a != nullptr;) {
    auto subs = a->get_subcommands();
    a = subs.empty() ? nullptr : subs.front();
    if (a != nullptr) name += " " + a->get_name();
  }
  return name;
}

// The first line of an exception's text: the cause (LibTorch's c10::Error appends a backtrace).
std::string FirstLine(const char* what) {
  const std::string text = what != nullptr ? what : "";
  return text.substr(0, text.find('\n'));
}

}  // namespace

int main(int argc, char** argv) {
  mixture::SetCommandLine(argc, argv);  // summary.json records the command that made a run
  mixture::InitLogging();
  CLI::App app{"mixture: mixed-initiative multi-agent apprenticeship learning (MixTURE)"};
  app.require_subcommand(1);
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "trace|debug|info|warn|error|off")
      ->capture_default_str();
  mixture::Status result;
  app.parse_complete_callback([&] {
    mixture::Status st = mixture::SetLogLevel(log_level);
    if (!st.ok()) throw CLI::ValidationError("--log-level", st.message());
  });
  mixture::tools::RegisterEnvsCommand(app, &result);
  mixture::tools::RegisterDemosCommand(app, &result);
  mixture::tools::RegisterBenchCommand(app, &result);
  mixture::tools::RegisterTrainCommands(app, &result);
  mixture::tools::RegisterRecordCommand(app, &result);
  mixture::tools::RegisterWatchCommand(app, &result);
  mixture::tools::RegisterStudyCommands(app, &result);
  mixture::tools::RegisterResultsCommand(app, &result);
  // A word that is no subcommand is left over (CLI11 would report "A subcommand is required", or
  // print the main help for `mixture bogus --help` and exit 0): named, and a non-zero exit.
  auto unknown_subcommand = [&app]() -> int {
    if (!app.get_subcommands().empty() || app.remaining().empty()) return 0;
    std::string names;
    auto named = [](CLI::App* a) { return !a->get_name().empty(); };
    for (const CLI::App* sub : app.get_subcommands(named)) names += (names.empty() ? "" : ", ") + sub->get_name();
    std::fprintf(stderr, "mixture: unknown subcommand '%s' (subcommands: %s; see --help)\n",
                 app.remaining().front().c_str(), names.c_str());
    return 2;
  };
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    if (const int rc = unknown_subcommand()) return rc;
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    if (const int rc = unknown_subcommand()) return rc;
    std::fprintf(stderr, "mixture: %s (see --help)\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    // Last resort: every failure a role expects is a Status; an exception of a dependency that
    // reached here is still one line and a non-zero exit, not an abort with a backtrace.
    std::fprintf(stderr, "%s: unexpected error: %s\n", CommandName(app).c_str(),
                 FirstLine(e.what()).c_str());
    return 1;
  } catch (...) {
    std::fprintf(stderr, "%s: unexpected error (an exception of unknown type)\n",
                 CommandName(app).c_str());
    return 1;
  }
  if (!result.ok()) {
    std::fprintf(stderr, "mixture: %s\n", result.message().c_str());
    return 1;
  }
  return 0;
}
