// `pianola status [QUEUE]`, `pianola cancel ID`, `pianola retry ID`: ControlRequests to the
// scheduler, each answered by the ControlReply with the same request id.
#include <cstdio>

#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/dds/bus.h"
#include "common/json.h"
#include "common/scheduling/client.h"
#include "scheduler/commands/commands.h"

namespace pianola {
namespace {

const std::vector<FlagSpec> kFlags = {
    {"json", false, "print the reply body as JSON"},
    {"timeout", true, "give up after S seconds without a reply (default 15)"},
    {"help", false, "show this help"},
};

int fail(const std::string& verb, const Status& st) {
  std::fprintf(stderr, "pianola %s: %s\n", verb.c_str(), st.message().c_str());
  return st.code() == ErrorCode::kInvalidArgument ? 2 : 1;
}

// Sends one ControlRequest and waits for its reply (status, cancel and retry are all safe to repeat).
Result<ControlReply> ask(const Args& args, const std::string& verb, const std::string& target, double timeout_s) {
  BusOptions bo = args.bus_options();
  bo.participant_name = "pianola-" + verb;
  auto bus = Bus::open(bo);
  if (!bus.ok()) return bus.status();
  return scheduler::control_request(
      **bus, ControlRequest{scheduler::random_request_id(verb), process_id(verb), verb, target}, timeout_s);
}

int run_verb(const std::string& verb, int argc, char** argv) {
  auto args = Args::parse(argc, argv, 2, kFlags, true);
  if (!args.ok()) return fail(verb, args.status());
  const bool status = verb == "status";
  if (args->has("help")) {
    std::printf("usage: pianola %s\n\n%s",
                status ? "status [QUEUE] [--json] [--timeout S]" : (verb + " QUEUE|JOB [--json] [--timeout S]").c_str(),
                flag_help(kFlags, true).c_str());
    return 0;
  }
  const auto& pos = args->positionals();
  if (pos.size() > 1 || (!status && pos.size() != 1))
    return fail(verb, invalid_argument(status ? "give at most one queue id" : "give one queue or job id"));
  auto timeout = args->get_double("timeout", 15.0);
  if (!timeout.ok()) return fail(verb, timeout.status());
  if (!(*timeout > 0 && *timeout < 1e6))
    return fail(verb, invalid_argument("--timeout must be a number of seconds > 0"));
  auto reply = ask(*args, verb, pos.empty() ? "" : pos[0], *timeout);
  if (!reply.ok()) return fail(verb, reply.status());
  if (!reply->ok) {
    if (args->has("json")) std::printf("%s\n", to_json(*reply).c_str());
    std::fprintf(stderr, "pianola %s: %s\n", verb.c_str(), reply->error.c_str());
    return 1;
  }
  if (args->has("json"))
    std::printf("%s\n", reply->body_json.c_str());
  else if (status)
    std::printf("%s", scheduler::status_text(reply->body_json).c_str());
  else
    std::printf("%s %s: done\n", verb.c_str(), pos[0].c_str());
  return 0;
}

}  // namespace

Command status_command() {
  return {"status", "queues and jobs of the scheduler",
          [](int argc, char** argv) { return run_verb("status", argc, argv); }};
}
Command cancel_command() {
  return {"cancel", "cancel a queue or job", [](int argc, char** argv) { return run_verb("cancel", argc, argv); }};
}
Command retry_command() {
  return {"retry", "queue a failed or cancelled job (or queue) again",
          [](int argc, char** argv) { return run_verb("retry", argc, argv); }};
}

}  // namespace pianola
