// Checkpoints over real loopback DDS: multi-chunk files bit-exact within and across vendors, late
// joiners, versions, corrupt and missing chunks, unknown jobs, pruning of old versions; and the
// `pianola ckpt serve | pull | list` commands as real processes.
//
// The checkpoint topics have fixed names, shared by every test process on this domain: each test
// uses job ids private to it (test name + pid), and tolerates other tests' checkpoints on the bus.
#include <filesystem>
#include <fstream>
#include <future>
#include <signal.h>
#include <sstream>
#include <thread>
#include <tuple>
#include <unistd.h>

#include <gtest/gtest.h>

#include "common/checkpoint/archive.h"
#include "common/checkpoint/transport.h"
#include "common/process.h"
#include "common/sha256.h"
#include "tests/common/test_bus.h"

namespace pianola {
namespace {

namespace fs = std::filesystem;
using testing::open_bus;
using namespace std::chrono_literals;

// A job id no other test (or test process) uses.
std::string private_job(const std::string& what = "job") {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string id =
      std::string(info->test_suite_name()) + "." + info->name() + "." + what + "." + std::to_string(::getpid());
  for (char& c : id)
    if (c == '/') c = '_';
  return id;
}

// An encoded archive of about `floats` * 4 bytes, its values derived from `seed`.
std::vector<uint8_t> archive_bytes(const std::string& job, uint64_t version, size_t floats, uint32_t seed = 1) {
  Archive a;
  a.metadata["job_id"] = job;
  a.metadata["version"] = std::to_string(version);
  a.metadata["learner_steps"] = std::to_string(version * 1000);
  a.metadata["env_steps"] = std::to_string(version * 5000);
  Tensor t;
  t.name = "actor.weights";
  t.shape = {static_cast<uint32_t>(floats)};
  t.values.resize(floats);
  uint32_t x = seed * 2654435761u + static_cast<uint32_t>(version);
  for (auto& v : t.values) {
    x = x * 1664525u + 1013904223u;
    v = static_cast<float>(x >> 8) / 16777216.0f - 0.5f;
  }
  a.tensors.push_back(std::move(t));
  return encode_archive(a);
}

constexpr size_t kMultiChunkFloats = 917000;  // ~3.5 MiB: 4 chunks of 1 MiB

std::unique_ptr<CheckpointPublisher> make_publisher(Bus& bus, int keep = 2) {
  auto p = CheckpointPublisher::create(bus, "test-learner@" + std::to_string(::getpid()), keep);
  EXPECT_TRUE(p.ok()) << p.status().message();
  return p.ok() ? std::move(p).value() : nullptr;
}

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

using VendorPair = std::tuple<Vendor, Vendor>;
std::string pair_name(const ::testing::TestParamInfo<VendorPair>& info) {
  return std::string(testing::vendor_label(std::get<0>(info.param))) + "To" +
         testing::vendor_label(std::get<1>(info.param));
}

class CheckpointPairs : public ::testing::TestWithParam<VendorPair> {};

TEST_P(CheckpointPairs, LateJoiningPullerGetsAMultiChunkFileBitExact) {
  const auto [pv, rv] = GetParam();
  const std::string job = private_job();
  const auto file = archive_bytes(job, 3, kMultiChunkFloats);
  ASSERT_GT(file.size(), 3u * kCheckpointChunkBytes);
  auto pbus = open_bus(pv, "learner");
  ASSERT_TRUE(pbus);
  auto pub = make_publisher(*pbus);
  ASSERT_TRUE(pub);
  ASSERT_TRUE(pub->publish(job, 3, 3000, 15000, file).ok());

  // The puller's process joins only after the publish returned (transient-local history).
  auto rbus = open_bus(rv, "puller");
  ASSERT_TRUE(rbus);
  CheckpointManifest m;
  auto got = pull_checkpoint(*rbus, job, std::nullopt, 8s, &m);
  ASSERT_TRUE(got.ok()) << got.status().message();
  EXPECT_TRUE(*got == file) << "the pulled file differs from the published one";
  EXPECT_EQ(m.version, 3u);
  EXPECT_EQ(m.total_bytes, file.size());
  EXPECT_EQ(m.num_chunks, 4u);
  EXPECT_EQ(m.chunk_bytes, kCheckpointChunkBytes);
  EXPECT_EQ(m.learner_steps, 3000u);
  EXPECT_EQ(m.env_steps, 15000u);
  EXPECT_TRUE(contains(m.origin, "test-learner@")) << m.origin;
  EXPECT_TRUE(decode_archive(*got, "pulled").ok());
}

TEST_P(CheckpointPairs, PullWaitsForACheckpointPublishedLater) {
  const auto [pv, rv] = GetParam();
  const std::string job = private_job();
  auto pbus = open_bus(pv, "learner");
  auto rbus = open_bus(rv, "puller");
  ASSERT_TRUE(pbus && rbus);
  auto pulled = std::async(std::launch::async, [&] { return pull_checkpoint(*rbus, job, 1, 8s); });
  std::this_thread::sleep_for(300ms);  // the puller is subscribed and waiting
  const auto file = archive_bytes(job, 1, 300000);
  auto pub = make_publisher(*pbus);
  ASSERT_TRUE(pub);
  ASSERT_TRUE(pub->publish(job, 1, 1, 1, file).ok());
  auto got = pulled.get();
  ASSERT_TRUE(got.ok()) << got.status().message();
  EXPECT_TRUE(*got == file);
}

INSTANTIATE_TEST_SUITE_P(Vendors, CheckpointPairs,
                         ::testing::Values(std::make_tuple(Vendor::kCyclone, Vendor::kCyclone),
                                           std::make_tuple(Vendor::kFastDds, Vendor::kFastDds),
                                           std::make_tuple(Vendor::kCyclone, Vendor::kFastDds),
                                           std::make_tuple(Vendor::kFastDds, Vendor::kCyclone)),
                         pair_name);

class CheckpointVendor : public ::testing::TestWithParam<Vendor> {};

TEST_P(CheckpointVendor, PullsTheNewestOrExactlyTheVersionAsked) {
  const std::string job = private_job();
  auto pbus = open_bus(GetParam(), "learner");
  ASSERT_TRUE(pbus);
  auto pub = make_publisher(*pbus, 3);
  ASSERT_TRUE(pub);
  std::vector<std::vector<uint8_t>> files;
  for (uint64_t v = 1; v <= 3; ++v) {
    files.push_back(archive_bytes(job, v, 200000 + v));
    ASSERT_TRUE(pub->publish(job, v, v, v, files.back()).ok());
  }
  auto rbus = open_bus(GetParam(), "puller");
  ASSERT_TRUE(rbus);
  auto v2 = pull_checkpoint(*rbus, job, 2, 8s);
  ASSERT_TRUE(v2.ok()) << v2.status().message();
  EXPECT_TRUE(*v2 == files[1]);
  CheckpointManifest m;
  auto newest = pull_checkpoint(*rbus, job, std::nullopt, 8s, &m);
  ASSERT_TRUE(newest.ok()) << newest.status().message();
  EXPECT_EQ(m.version, 3u);
  EXPECT_TRUE(*newest == files[2]);
}

TEST_P(CheckpointVendor, KeepVersionsUnregistersOlderVersions) {
  const std::string job = private_job();
  auto pbus = open_bus(GetParam(), "learner");
  ASSERT_TRUE(pbus);
  auto pub = make_publisher(*pbus, 2);
  ASSERT_TRUE(pub);
  for (uint64_t v = 1; v <= 4; ++v) ASSERT_TRUE(pub->publish(job, v, v, v, archive_bytes(job, v, 1000)).ok());
  const std::vector<std::pair<std::string, uint64_t>> kept = {{job, 3}, {job, 4}};
  EXPECT_EQ(pub->published(), kept);

  auto rbus = open_bus(GetParam(), "late-puller");
  ASSERT_TRUE(rbus);
  auto old = pull_checkpoint(*rbus, job, 1, 3s);  // Fast DDS discovery can take ~2.5 s (platform notes)
  ASSERT_FALSE(old.ok());
  EXPECT_EQ(old.status().code(), ErrorCode::kNotFound) << old.status().message();
  EXPECT_TRUE(contains(old.status().message(), "has v3, v4")) << old.status().message();
  auto listed = list_checkpoints(*rbus, 1s);
  ASSERT_TRUE(listed.ok());
  std::vector<uint64_t> versions;
  for (const auto& m : *listed)
    if (m.job_id == job) versions.push_back(m.version);
  EXPECT_EQ(versions, (std::vector<uint64_t>{3, 4}));

  ASSERT_TRUE(pub->withdraw(job, 3).ok());
  EXPECT_EQ(pub->withdraw(job, 3).code(), ErrorCode::kNotFound);
  auto after = list_checkpoints(*rbus, 1s);  // a new subscription no longer sees v3
  ASSERT_TRUE(after.ok());
  versions.clear();
  for (const auto& m : *after)
    if (m.job_id == job) versions.push_back(m.version);
  EXPECT_EQ(versions, (std::vector<uint64_t>{4}));
}

// Writes a manifest and chunks by hand, as a damaged or dying publisher would leave them.
struct HandPublisher {
  Publisher<CheckpointChunk> chunks;
  Publisher<CheckpointManifest> manifest;

  static HandPublisher open(Bus& bus) {
    HandPublisher h;
    auto c = bus.publisher<CheckpointChunk>(topics::kCheckpointChunks);
    auto m = bus.publisher<CheckpointManifest>(topics::kCheckpointManifests);
    EXPECT_TRUE(c.ok() && m.ok());
    if (c.ok()) h.chunks = std::move(c).value();
    if (m.ok()) h.manifest = std::move(m).value();
    return h;
  }
};

TEST_P(CheckpointVendor, ACorruptChunkIsRejectedNamingTheChunk) {
  const std::string job = private_job();
  auto pbus = open_bus(GetParam(), "damaged-learner");
  ASSERT_TRUE(pbus);
  const auto file = archive_bytes(job, 5, kMultiChunkFloats);
  auto msgs = make_checkpoint_messages(job, 5, 0, 0, file, "hand");
  ASSERT_EQ(msgs.chunks.size(), 4u);
  msgs.chunks[2].data[12345] ^= 0x40;  // one bit flipped in chunk 2
  auto hand = HandPublisher::open(*pbus);
  for (const auto& c : msgs.chunks) ASSERT_TRUE(hand.chunks.write(c).ok());
  ASSERT_TRUE(hand.manifest.write(msgs.manifest).ok());

  auto rbus = open_bus(GetParam(), "puller");
  ASSERT_TRUE(rbus);
  auto got = pull_checkpoint(*rbus, job, std::nullopt, 8s);
  ASSERT_FALSE(got.ok());
  EXPECT_EQ(got.status().code(), ErrorCode::kCorrupt) << got.status().message();
  EXPECT_TRUE(contains(got.status().message(), "chunk 2 of 4")) << got.status().message();
  EXPECT_TRUE(contains(got.status().message(), "SHA-256")) << got.status().message();
}

TEST_P(CheckpointVendor, MissingChunksTimeOutSayingHowMany) {
  const std::string job = private_job();
  auto pbus = open_bus(GetParam(), "dying-learner");
  ASSERT_TRUE(pbus);
  const auto file = archive_bytes(job, 2, kMultiChunkFloats);
  auto msgs = make_checkpoint_messages(job, 2, 0, 0, file, "hand");
  ASSERT_EQ(msgs.chunks.size(), 4u);
  auto hand = HandPublisher::open(*pbus);
  ASSERT_TRUE(hand.chunks.write(msgs.chunks[0]).ok());
  ASSERT_TRUE(hand.chunks.write(msgs.chunks[2]).ok());
  ASSERT_TRUE(hand.manifest.write(msgs.manifest).ok());

  auto rbus = open_bus(GetParam(), "puller");
  ASSERT_TRUE(rbus);
  auto got = pull_checkpoint(*rbus, job, 2, 4s);
  ASSERT_FALSE(got.ok());
  EXPECT_EQ(got.status().code(), ErrorCode::kTimeout) << got.status().message();
  EXPECT_TRUE(contains(got.status().message(), "2 of 4 chunks missing")) << got.status().message();
  EXPECT_TRUE(contains(got.status().message(), "index 1, 3")) << got.status().message();
}

TEST_P(CheckpointVendor, UnknownJobIsNotFoundListingWhatExists) {
  const std::string job = private_job("present");
  auto pbus = open_bus(GetParam(), "learner");
  ASSERT_TRUE(pbus);
  auto pub = make_publisher(*pbus);
  ASSERT_TRUE(pub);
  ASSERT_TRUE(pub->publish(job, 7, 0, 0, archive_bytes(job, 7, 100)).ok());
  auto rbus = open_bus(GetParam(), "puller");
  ASSERT_TRUE(rbus);
  const std::string missing = private_job("absent");
  auto got = pull_checkpoint(*rbus, missing, std::nullopt, 3s);
  ASSERT_FALSE(got.ok());
  EXPECT_EQ(got.status().code(), ErrorCode::kNotFound) << got.status().message();
  EXPECT_TRUE(contains(got.status().message(), missing)) << got.status().message();
  EXPECT_TRUE(contains(got.status().message(), "'" + job + "' (v7")) << got.status().message();
}

std::string vendor_param_name(const ::testing::TestParamInfo<Vendor>& info) {
  return testing::vendor_label(info.param);
}
INSTANTIATE_TEST_SUITE_P(Vendors, CheckpointVendor, ::testing::Values(Vendor::kCyclone, Vendor::kFastDds),
                         vendor_param_name);

TEST(CheckpointMessages, CutIntoHashedChunksOfTheGivenSize) {
  std::vector<uint8_t> file(2500);
  for (size_t i = 0; i < file.size(); ++i) file[i] = static_cast<uint8_t>(i * 7);
  auto msgs = make_checkpoint_messages("j", 4, 10, 20, file, "o", 1000);
  EXPECT_EQ(msgs.manifest.num_chunks, 3u);
  EXPECT_EQ(msgs.manifest.total_bytes, 2500u);
  ASSERT_EQ(msgs.chunks.size(), 3u);
  EXPECT_EQ(msgs.chunks[2].data.size(), 500u);
  EXPECT_EQ(msgs.manifest.sha256, sha256_hex(file));
  std::vector<uint8_t> joined;
  for (uint32_t i = 0; i < 3; ++i) {
    EXPECT_EQ(msgs.chunks[i].index, i);
    EXPECT_EQ(msgs.manifest.chunk_sha256[i], sha256_hex(msgs.chunks[i].data));
    joined.insert(joined.end(), msgs.chunks[i].data.begin(), msgs.chunks[i].data.end());
  }
  EXPECT_EQ(joined, file);
  EXPECT_FALSE(validate(msgs.manifest).has_value());
}

TEST(CheckpointPublisherArgs, EmptyJobOrFileIsAnInvalidArgument) {
  auto bus = open_bus(Vendor::kCyclone);
  ASSERT_TRUE(bus);
  auto pub = make_publisher(*bus);
  ASSERT_TRUE(pub);
  EXPECT_EQ(pub->publish("", 1, 0, 0, std::vector<uint8_t>(10)).code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(pub->publish("j", 1, 0, 0, {}).code(), ErrorCode::kInvalidArgument);
}

// ---- the commands, as real processes ----------------------------------------------------------

// A fresh directory, removed with its contents at the end of the test.
class TempDir {
 public:
  TempDir() {
    const char* base = std::getenv("TMPDIR");
    std::string tmpl = std::string(base && *base ? base : "/tmp") + "/pianola_checkpoint_test.XXXXXX";
    std::vector<char> buf(tmpl.begin(), tmpl.end());
    buf.push_back('\0');
    PIANOLA_CHECK(::mkdtemp(buf.data()) != nullptr);
    path_ = buf.data();
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

std::vector<std::string> dds_flags(Vendor v) {
  return {"--dds", std::string(vendor_name(v)), "--domain", std::to_string(PIANOLA_TEST_DOMAIN)};
}

struct CliRun {
  int rc = -1;
  std::string out;  // stdout and stderr
};

// Runs `pianola ARGS --dds V --domain D`, capturing stdout and stderr together.
CliRun pianola(std::vector<std::string> args, Vendor v) {
  std::vector<std::string> argv = {"/bin/sh", "-c", "exec \"$0\" \"$@\" 2>&1", PIANOLA_BINARY};
  argv.insert(argv.end(), args.begin(), args.end());
  for (auto& f : dds_flags(v)) argv.push_back(f);
  auto child = ChildProcess::spawn(argv, {{}, true, {}});
  EXPECT_TRUE(child.ok()) << child.status().message();
  CliRun r;
  if (!child.ok()) return r;
  r.out = child->read_stdout();
  r.rc = child->wait(30s).value_or(-1);
  return r;
}

// `pianola ckpt serve DIR` in the background, its stderr going to `log`.
ChildProcess start_serve(const std::string& dir, const std::string& log, Vendor v) {
  std::vector<std::string> argv = {
      "/bin/sh", "-c", "log=$1; shift; exec \"$0\" \"$@\" 2>\"$log\"", PIANOLA_BINARY, log, "ckpt", "serve", dir,
      "--scan",  "0.2"};
  for (auto& f : dds_flags(v)) argv.push_back(f);
  auto child = ChildProcess::spawn(argv, {});
  PIANOLA_CHECK(child.ok(), "could not start pianola ckpt serve");
  return std::move(child).value();
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_bytes(const std::string& path, const std::vector<uint8_t>& bytes) {
  fs::create_directories(fs::path(path).parent_path());
  ASSERT_TRUE(write_file_atomic(path, bytes).ok());
}

size_t count_lines_with(const std::string& text, const std::string& needle) {
  std::istringstream in(text);
  size_t n = 0;
  for (std::string l; std::getline(in, l);) n += contains(l, needle) ? 1 : 0;
  return n;
}

class ServeCli : public ::testing::TestWithParam<VendorPair> {};

TEST_P(ServeCli, ServesADirectoryAfterThePublisherIsGone) {
  const auto [sv, cv] = GetParam();
  TempDir dir;
  const std::string job = private_job();
  const auto file = archive_bytes(job, 1, 400000);  // 1.5 MiB: 2 chunks
  {
    // A learner publishes its checkpoint and writes it where the store looks, then exits.
    auto lbus = open_bus(cv, "learner");
    ASSERT_TRUE(lbus);
    auto pub = make_publisher(*lbus);
    ASSERT_TRUE(pub);
    ASSERT_TRUE(pub->publish(job, 1, 1000, 5000, file).ok());
    write_bytes(dir.path() + "/" + job + "/v1.pnl", file);
  }
  const std::string log = dir.path() + "/.serve.log";
  ChildProcess serve = start_serve(dir.path(), log, sv);

  const std::string out = dir.path() + "/pulled.pnl";
  CliRun r = pianola({"ckpt", "pull", job, "--out", out, "--timeout", "8"}, cv);
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_TRUE(contains(r.out, "v1")) << r.out;
  EXPECT_TRUE(contains(r.out, "ckpt-serve@")) << "pulled from the store, not the learner: " << r.out;
  auto pulled = read_file(out);
  ASSERT_TRUE(pulled.ok()) << pulled.status().message();
  EXPECT_TRUE(*pulled == file) << "the pulled file differs from the original";

  // A file added later, directly in DIR with its job and version in the metadata, is found by a rescan.
  const std::string flat_job = private_job("flat");
  const auto flat = archive_bytes(flat_job, 9, 1000, 2);
  write_bytes(dir.path() + "/flat.pnl", flat);
  r = pianola({"ckpt", "pull", flat_job, "--version", "9", "--out", out, "--timeout", "8"}, cv);
  ASSERT_EQ(r.rc, 0) << r.out;
  pulled = read_file(out);
  ASSERT_TRUE(pulled.ok());
  EXPECT_TRUE(*pulled == flat);

  r = pianola({"ckpt", "list", "--json", "--wait", "3"}, cv);
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_TRUE(
      contains(r.out, "{\"job_id\":\"" + job + "\",\"version\":1,\"total_bytes\":" + std::to_string(file.size()) + ","))
      << r.out;
  EXPECT_TRUE(contains(r.out, "{\"job_id\":\"" + flat_job + "\",\"version\":9,")) << r.out;
  EXPECT_TRUE(contains(r.out, "\"learner_steps\":9000,\"env_steps\":45000,")) << "steps from the metadata: " << r.out;

  serve.signal(SIGTERM);
  EXPECT_EQ(serve.wait(10s), std::optional<int>(0)) << read_text(log);
}

TEST_P(ServeCli, ACorruptFileIsSkippedOnceAndServeKeepsRunning) {
  const auto [sv, cv] = GetParam();
  TempDir dir;
  const std::string job = private_job();
  auto good = archive_bytes(job, 1, 1000);
  write_bytes(dir.path() + "/" + job + "/v1.pnl", good);
  auto truncated = archive_bytes(job, 2, 1000);
  truncated.resize(truncated.size() - 100);
  write_bytes(dir.path() + "/" + job + "/v2.pnl", truncated);
  const std::string log = dir.path() + "/.serve.log";
  ChildProcess serve = start_serve(dir.path(), log, sv);

  const std::string out = dir.path() + "/pulled.pnl";
  CliRun r = pianola({"ckpt", "pull", job, "--version", "2", "--out", out, "--timeout", "3"}, cv);
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "has v1")) << r.out;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(::kill(serve.pid(), 0), 0) << "serve died";

  serve.signal(SIGTERM);
  ASSERT_EQ(serve.wait(10s), std::optional<int>(0)) << read_text(log);
  const std::string text = read_text(log);
  EXPECT_EQ(count_lines_with(text, "skipping " + dir.path() + "/" + job + "/v2.pnl"), 1u)
      << "one line per bad file, not one per rescan:\n"
      << text;
}

INSTANTIATE_TEST_SUITE_P(Vendors, ServeCli,
                         ::testing::Values(std::make_tuple(Vendor::kCyclone, Vendor::kFastDds),
                                           std::make_tuple(Vendor::kFastDds, Vendor::kCyclone)),
                         pair_name);

TEST(PullCli, RejectsACorruptOrNonArchiveCheckpointAndWritesNothing) {
  for (Vendor v : {Vendor::kCyclone, Vendor::kFastDds}) {
    SCOPED_TRACE(vendor_name(v));
    TempDir dir;
    auto bus = open_bus(v, "damaged-learner");
    ASSERT_TRUE(bus);
    // Chunk 1 damaged in transit-proof form: its hash in the manifest is of the good bytes.
    const std::string job = private_job(std::string(vendor_name(v)) + ".bad-chunk");
    auto msgs = make_checkpoint_messages(job, 1, 0, 0, archive_bytes(job, 1, 400000), "hand");
    msgs.chunks[1].data[7] ^= 1;
    auto hand = HandPublisher::open(*bus);
    for (const auto& c : msgs.chunks) ASSERT_TRUE(hand.chunks.write(c).ok());
    ASSERT_TRUE(hand.manifest.write(msgs.manifest).ok());
    // Hashes fine, but not an archive (a truncated file published as it was).
    const std::string job2 = private_job(std::string(vendor_name(v)) + ".truncated");
    auto cut = archive_bytes(job2, 1, 1000);
    cut.resize(cut.size() / 2);
    auto pub = make_publisher(*bus);
    ASSERT_TRUE(pub);
    ASSERT_TRUE(pub->publish(job2, 1, 0, 0, cut).ok());

    const std::string out = dir.path() + "/out.pnl";
    CliRun r = pianola({"ckpt", "pull", job, "--out", out, "--timeout", "8"}, v);
    EXPECT_EQ(r.rc, 1) << r.out;
    EXPECT_TRUE(contains(r.out, "chunk 1 of 2")) << r.out;
    EXPECT_TRUE(contains(r.out, "nothing written")) << r.out;
    EXPECT_FALSE(fs::exists(out));
    r = pianola({"ckpt", "pull", job2, "--out", out, "--timeout", "8"}, v);
    EXPECT_EQ(r.rc, 1) << r.out;
    EXPECT_TRUE(contains(r.out, "nothing written")) << r.out;
    EXPECT_FALSE(fs::exists(out));
  }
}

}  // namespace
}  // namespace pianola
