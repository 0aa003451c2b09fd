// SHA-256 against FIPS 180-4 vectors and /usr/bin/sha256sum; the archive format's round trip and its
// behaviour on truncated and damaged input; atomic file writes; key = value text.
#include "common/checkpoint/archive.h"

#include <atomic>
#include <bit>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <dirent.h>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <thread>
#include <unistd.h>

#include <gtest/gtest.h>

#include "common/sha256.h"

namespace pianola {
namespace {

std::span<const uint8_t> as_bytes(const std::string& s) {
  return {reinterpret_cast<const uint8_t*>(s.data()), s.size()};
}

// A fresh directory under TMPDIR, removed (with its files) at the end of the test.
class TempDir {
 public:
  TempDir() {
    const char* base = std::getenv("TMPDIR");
    std::string tmpl = std::string(base && *base ? base : "/tmp") + "/pianola_archive_test.XXXXXX";
    std::vector<char> buf(tmpl.begin(), tmpl.end());
    buf.push_back('\0');
    PIANOLA_CHECK(::mkdtemp(buf.data()) != nullptr);
    path_ = buf.data();
  }
  ~TempDir() {
    for (const std::string& f : files()) std::remove((path_ + "/" + f).c_str());
    ::rmdir(path_.c_str());
  }
  const std::string& path() const { return path_; }
  std::vector<std::string> files() const {
    std::vector<std::string> out;
    DIR* d = ::opendir(path_.c_str());
    if (d == nullptr) return out;
    while (const dirent* e = ::readdir(d)) {
      const std::string n = e->d_name;
      if (n != "." && n != "..") out.push_back(n);
    }
    ::closedir(d);
    std::sort(out.begin(), out.end());
    return out;
  }

 private:
  std::string path_;
};

std::vector<uint8_t> random_bytes(std::mt19937_64& rng, size_t n) {
  std::vector<uint8_t> v(n);
  for (uint8_t& b : v) b = static_cast<uint8_t>(rng());
  return v;
}

// ------------------------------------------------------------------------------------------------
// SHA-256

TEST(Sha256, FipsVectors) {
  EXPECT_EQ(sha256_hex(as_bytes("")), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex(as_bytes("abc")), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex(as_bytes("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq")),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(sha256_hex(as_bytes(std::string(1000000, 'a'))),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256, IncrementalUpdatesInAnySplitMatchOneShot) {
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    const std::vector<uint8_t> data = random_bytes(rng, rng() % 700);
    Sha256 h;
    size_t pos = 0;
    while (pos < data.size()) {
      const size_t n = std::min<size_t>(data.size() - pos, rng() % 130);
      h.update(std::span<const uint8_t>(data).subspan(pos, n));
      pos += n;
    }
    const std::array<uint8_t, 32> d = h.finish();
    Sha256 one;
    one.update(data);
    EXPECT_EQ(d, one.finish()) << "length " << data.size();
  }
}

// The oracle: coreutils' sha256sum on the same bytes, one process for all the files.
TEST(Sha256, MatchesSha256sumOnRandomBuffers) {
  ASSERT_EQ(::access("/usr/bin/sha256sum", X_OK), 0) << "needs /usr/bin/sha256sum (coreutils)";
  TempDir dir;
  std::mt19937_64 rng(20240611);
  std::vector<size_t> lengths;
  for (size_t n = 0; n <= 1000; ++n) lengths.push_back(n);
  for (size_t n : {size_t{1} << 20, (size_t{1} << 20) + 1, size_t{3} * 1000 * 1000 + 17, size_t{4} << 20})
    lengths.push_back(n);
  std::vector<std::string> expected;
  std::string args;
  for (size_t i = 0; i < lengths.size(); ++i) {
    const std::vector<uint8_t> data = random_bytes(rng, lengths[i]);
    const std::string name = "b" + std::to_string(i);
    std::ofstream(dir.path() + "/" + name, std::ios::binary)
        .write(reinterpret_cast<const char*>(data.data()), static_cast<std::streamsize>(data.size()));
    expected.push_back(sha256_hex(data));
    args += " " + name;
  }
  const std::string cmd = "cd '" + dir.path() + "' && /usr/bin/sha256sum" + args;
  FILE* p = ::popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[4096];
  size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof(buf), p)) > 0) out.append(buf, n);
  ASSERT_EQ(::pclose(p), 0) << out;
  std::istringstream lines(out);
  std::string digest, name;
  size_t i = 0;
  while (lines >> digest >> name) {
    ASSERT_LT(i, expected.size());
    EXPECT_EQ(name, "b" + std::to_string(i));
    EXPECT_EQ(digest, expected[i]) << "length " << lengths[i];
    ++i;
  }
  EXPECT_EQ(i, expected.size());
}

// ------------------------------------------------------------------------------------------------
// Archives

std::string random_token(std::mt19937_64& rng, const std::string& alphabet, size_t min_len, size_t max_len) {
  const size_t n = min_len + rng() % (max_len - min_len + 1);
  std::string s;
  for (size_t i = 0; i < n; ++i) s.push_back(alphabet[rng() % alphabet.size()]);
  return s;
}

const std::string kKeyChars = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.-";

Archive random_archive(std::mt19937_64& rng) {
  Archive a;
  const int nmeta = static_cast<int>(rng() % 6);
  for (int i = 0; i < nmeta; ++i) {
    // Values: inner spaces, '=' and '#' are allowed; the ends are not spaces (values are trimmed).
    std::string v = random_token(rng, kKeyChars + " =#/:,", 0, 20);
    while (!v.empty() && v.back() == ' ') v.pop_back();
    while (!v.empty() && v.front() == ' ') v.erase(v.begin());
    a.metadata[random_token(rng, kKeyChars, 1, 12)] = v;
  }
  const int ntensors = static_cast<int>(rng() % 5);
  std::uniform_real_distribution<float> u(-10.0f, 10.0f);
  for (int i = 0; i < ntensors; ++i) {
    Tensor t;
    t.name = "t" + std::to_string(i) + "." + random_token(rng, kKeyChars, 0, 10);
    const int rank = static_cast<int>(rng() % 4);
    size_t n = 1;
    for (int d = 0; d < rank; ++d) {
      t.shape.push_back(static_cast<uint32_t>(rng() % 6));
      n *= t.shape.back();
    }
    for (size_t k = 0; k < n; ++k) t.values.push_back(u(rng));
    a.tensors.push_back(std::move(t));
  }
  return a;
}

Archive small_archive() {
  Archive a;
  a.metadata = {{"job_id", "j1"}, {"learner.batch_size", "256"}, {"note", "a = b, c"}};
  a.tensors.push_back({"actor.fc0.weight", {2, 3}, {1, 2, 3, 4, 5, 6}});
  a.tensors.push_back({"actor.fc0.bias", {2}, {0.5f, -0.5f}});
  a.tensors.push_back({"scalar", {}, {42.0f}});
  return a;
}

TEST(Archive, RandomArchivesRoundTrip) {
  std::mt19937_64 rng(1);
  for (int trial = 0; trial < 300; ++trial) {
    const Archive a = random_archive(rng);
    const std::vector<uint8_t> bytes = encode_archive(a);
    Result<Archive> b = decode_archive(bytes, "random.pnl");
    ASSERT_TRUE(b.ok()) << b.status().message();
    EXPECT_EQ(b->metadata, a.metadata);
    EXPECT_EQ(b->tensors, a.tensors);
    EXPECT_EQ(encode_archive(*b), bytes);
  }
}

TEST(Archive, LayoutIsTheDocumentedOne) {
  Archive a;
  a.metadata = {{"k", "v"}};
  a.tensors.push_back({"w", {2}, {1.0f, -2.0f}});
  const std::vector<uint8_t> bytes = encode_archive(a);
  std::vector<uint8_t> want = {'P', 'N', 'L',  'A', 'R', 'C', 'H', '1', 6, 0,   0, 0, 'k', ' ', '=',
                               ' ', 'v', '\n', 1,   0,   0,   0,   1,   0, 'w', 1, 2, 0,   0,   0};
  for (float f : {1.0f, -2.0f}) {
    const uint32_t u = std::bit_cast<uint32_t>(f);
    for (int i = 0; i < 4; ++i) want.push_back(static_cast<uint8_t>(u >> (8 * i)));
  }
  const std::string hash = sha256_hex(want);
  for (size_t i = 0; i < 32; ++i) want.push_back(static_cast<uint8_t>(std::stoi(hash.substr(2 * i, 2), nullptr, 16)));
  EXPECT_EQ(bytes, want);
}

TEST(Archive, NonFiniteValuesRoundTripBitExactly) {
  Archive a;
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  a.tensors.push_back({"x", {4}, {nan, inf, -inf, -0.0f}});
  Result<Archive> b = decode_archive(encode_archive(a), "x.pnl");
  ASSERT_TRUE(b.ok()) << b.status().message();
  ASSERT_EQ(b->tensors.size(), 1u);
  EXPECT_EQ(std::memcmp(b->tensors[0].values.data(), a.tensors[0].values.data(), 4 * sizeof(float)), 0);
}

TEST(Archive, FindAndGet) {
  const Archive a = small_archive();
  ASSERT_NE(a.find("actor.fc0.bias"), nullptr);
  EXPECT_EQ(a.find("actor.fc0.bias")->values.size(), 2u);
  EXPECT_EQ(a.find("nope"), nullptr);
  Result<std::string> v = a.get("job_id", "ckpt.pnl");
  ASSERT_TRUE(v.ok());
  EXPECT_EQ(*v, "j1");
  Result<std::string> missing = a.get("seed", "ckpt.pnl");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), ErrorCode::kNotFound);
  EXPECT_NE(missing.status().message().find("ckpt.pnl"), std::string::npos) << missing.status().message();
  EXPECT_NE(missing.status().message().find("'seed'"), std::string::npos) << missing.status().message();
}

TEST(Archive, EveryTruncationIsAnErrorNamingTheFile) {
  const std::vector<uint8_t> bytes = encode_archive(small_archive());
  for (size_t n = 0; n < bytes.size(); ++n) {
    Result<Archive> r = decode_archive(std::span<const uint8_t>(bytes).first(n), "cut.pnl");
    ASSERT_FALSE(r.ok()) << "length " << n;
    EXPECT_EQ(r.status().code(), ErrorCode::kCorrupt) << n;
    EXPECT_EQ(r.status().message().rfind("cut.pnl: ", 0), 0u) << n << ": " << r.status().message();
    EXPECT_NE(r.status().message().find("truncated"), std::string::npos) << n << ": " << r.status().message();
  }
}

TEST(Archive, TruncationMessageNamesTheTensorAndOffset) {
  Archive a;
  a.tensors.push_back({"actor.fc0.weight", {256, 1144}, std::vector<float>(256 * 1144, 0.25f)});
  const std::vector<uint8_t> bytes = encode_archive(a);
  Result<Archive> r = decode_archive(std::span<const uint8_t>(bytes).first(1000), "ckpt.pnl");
  ASSERT_FALSE(r.ok());
  const std::string& m = r.status().message();
  EXPECT_NE(m.find("ckpt.pnl: truncated at byte 1000 (reading tensor 'actor.fc0.weight' values at byte 43"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("'actor.fc0.weight'"), std::string::npos) << m;
  EXPECT_NE(m.find("pull"), std::string::npos) << m;
}

TEST(Archive, EverySingleBitFlipIsCorruptAndDamageToValuesIsAHashMismatch) {
  const std::vector<uint8_t> bytes = encode_archive(small_archive());
  // The last tensor ('scalar': 4 value bytes) ends right before the 32-byte hash.
  const size_t values_begin = bytes.size() - 32 - 4;
  for (size_t pos = 0; pos < bytes.size(); ++pos) {
    for (int bit = 0; bit < 8; ++bit) {
      std::vector<uint8_t> b = bytes;
      b[pos] ^= static_cast<uint8_t>(1u << bit);
      Result<Archive> r = decode_archive(b, "flip.pnl");
      ASSERT_FALSE(r.ok()) << pos << ":" << bit;
      EXPECT_EQ(r.status().code(), ErrorCode::kCorrupt);
      EXPECT_EQ(r.status().message().rfind("flip.pnl: ", 0), 0u) << r.status().message();
      if (pos >= values_begin) {
        EXPECT_NE(r.status().message().find("does not match its SHA-256"), std::string::npos)
            << pos << ":" << bit << ": " << r.status().message();
      }
    }
  }
}

TEST(Archive, RandomDamageIsAlwaysCorruptMostlyAHashMismatch) {
  std::mt19937_64 rng(3);
  int mismatches = 0, trials = 0;
  for (int trial = 0; trial < 400; ++trial) {
    Archive a = random_archive(rng);
    a.tensors.push_back({"big", {64, 64}, std::vector<float>(64 * 64, 1.0f)});
    std::vector<uint8_t> b = encode_archive(a);
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips; ++f) b[rng() % b.size()] ^= static_cast<uint8_t>(1 + rng() % 255);
    Result<Archive> r = decode_archive(b, "damaged.pnl");
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), ErrorCode::kCorrupt);
    EXPECT_EQ(r.status().message().rfind("damaged.pnl: ", 0), 0u) << r.status().message();
    mismatches += r.status().message().find("SHA-256") != std::string::npos;
    ++trials;
  }
  // The 16 KiB of values dominate the file, so nearly all damage lands where only the hash sees it.
  EXPECT_GT(mismatches, trials * 9 / 10);
}

TEST(Archive, GarbageAndHugeLengthFieldsFailFastWithoutAllocating) {
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<uint8_t> b = random_bytes(rng, rng() % 200);
    if (trial % 2 == 0 && b.size() >= 8) std::memcpy(b.data(), "PNLARCH1", 8);
    EXPECT_FALSE(decode_archive(b, "garbage").ok());
  }
  // Lengths near 2^32 must be checked against the bytes present before anything is allocated.
  auto with_hash = [](std::vector<uint8_t> b) {
    const std::string h = sha256_hex(b);
    for (size_t i = 0; i < 32; ++i) b.push_back(static_cast<uint8_t>(std::stoi(h.substr(2 * i, 2), nullptr, 16)));
    return b;
  };
  const std::vector<std::vector<uint8_t>> crafted = {
      // metadata length 0xFFFFFFFF
      {'P', 'N', 'L', 'A', 'R', 'C', 'H', '1', 0xFF, 0xFF, 0xFF, 0xFF},
      // 0xFFFFFFFF tensors
      {'P', 'N', 'L', 'A', 'R', 'C', 'H', '1', 0, 0, 0, 0, 0xFF, 0xFF, 0xFF, 0xFF},
      // one tensor of rank 4 with dims 0xFFFFFFFF (2^128 elements)
      {'P', 'N', 'L',  'A',  'R',  'C',  'H',  '1',  0,    0,    0,    0,    1,    0,    0,    0,    1,    0,
       'w', 4,   0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF},
      // one tensor of rank 255 (needs 1020 bytes of dims)
      {'P', 'N', 'L', 'A', 'R', 'C', 'H', '1', 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 255},
  };
  for (const std::vector<uint8_t>& c : crafted) {
    for (const std::vector<uint8_t>& b : {c, with_hash(c)}) {
      Result<Archive> r = decode_archive(b, "crafted.pnl");
      ASSERT_FALSE(r.ok());
      EXPECT_EQ(r.status().code(), ErrorCode::kCorrupt);
      EXPECT_NE(r.status().message().find("crafted.pnl"), std::string::npos);
    }
  }
}

TEST(Archive, BadStructureUnderAValidHashIsReportedAsAWriterBug) {
  // Intact bytes (the hash matches) but a duplicate tensor name and unsorted metadata.
  auto finish = [](std::vector<uint8_t> b) {
    const std::string h = sha256_hex(b);
    for (size_t i = 0; i < 32; ++i) b.push_back(static_cast<uint8_t>(std::stoi(h.substr(2 * i, 2), nullptr, 16)));
    return b;
  };
  // Two tensors named 'w' of shape [0].
  const std::vector<uint8_t> dup = finish({'P', 'N', 'L', 'A', 'R', 'C', 'H', '1', 0, 0, 0,   0, 2, 0, 0, 0,  //
                                           1,   0,   'w', 1,   0,   0,   0,   0,   1, 0, 'w', 1, 0, 0, 0, 0});
  Result<Archive> r = decode_archive(dup, "dup.pnl");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("'w' appears twice"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("writer"), std::string::npos) << r.status().message();

  const std::string meta = "b = 1\na = 2\n";
  std::vector<uint8_t> unsorted = {'P', 'N', 'L', 'A', 'R', 'C', 'H', '1', static_cast<uint8_t>(meta.size()), 0, 0, 0};
  unsorted.insert(unsorted.end(), meta.begin(), meta.end());
  unsorted.insert(unsorted.end(), {0, 0, 0, 0});
  r = decode_archive(finish(unsorted), "unsorted.pnl");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("line 2"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("out of order"), std::string::npos) << r.status().message();
}

// ------------------------------------------------------------------------------------------------
// Files

TEST(Files, WriteAtomicThenReadBackLeavesNoTemporaryFile) {
  TempDir dir;
  const std::string path = dir.path() + "/ckpt.pnl";
  const std::vector<uint8_t> bytes = encode_archive(small_archive());
  ASSERT_TRUE(write_file_atomic(path, bytes).ok());
  Result<std::vector<uint8_t>> back = read_file(path);
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(*back, bytes);
  EXPECT_EQ(dir.files(), std::vector<std::string>{"ckpt.pnl"});

  ASSERT_TRUE(write_file_atomic(path, {}).ok());  // replaces, also with nothing
  back = read_file(path);
  ASSERT_TRUE(back.ok());
  EXPECT_TRUE(back->empty());
  EXPECT_EQ(dir.files(), std::vector<std::string>{"ckpt.pnl"});
}

TEST(Files, ConcurrentReadersSeeTheOldOrTheNewFileNeverAMix) {
  TempDir dir;
  const std::string path = dir.path() + "/policy.pnl";
  const std::vector<uint8_t> a(300000, 'a'), b(100000, 'b');
  ASSERT_TRUE(write_file_atomic(path, a).ok());
  std::atomic<bool> stop{false};
  std::atomic<int> reads{0}, torn{0};
  std::thread reader([&] {
    while (!stop.load()) {
      Result<std::vector<uint8_t>> r = read_file(path);
      if (!r.ok() || (*r != a && *r != b)) ++torn;
      ++reads;
    }
  });
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(write_file_atomic(path, i % 2 ? a : b).ok());
  stop = true;
  reader.join();
  EXPECT_EQ(torn.load(), 0) << "of " << reads.load() << " reads";
  EXPECT_GT(reads.load(), 0);
  EXPECT_EQ(dir.files(), std::vector<std::string>{"policy.pnl"});
}

TEST(Files, ErrorsNameThePathAndTheReason) {
  TempDir dir;
  const std::string missing_dir = dir.path() + "/no/such/dir/ckpt.pnl";
  Status s = write_file_atomic(missing_dir, std::vector<uint8_t>{1, 2, 3});
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), ErrorCode::kNotFound);
  EXPECT_NE(s.message().find(missing_dir), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("No such file or directory"), std::string::npos) << s.message();

  Result<std::vector<uint8_t>> r = read_file(dir.path() + "/absent.pnl");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kNotFound);
  EXPECT_NE(r.status().message().find("absent.pnl"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("No such file or directory"), std::string::npos) << r.status().message();

  r = read_file(dir.path());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("directory"), std::string::npos) << r.status().message();
}

// ------------------------------------------------------------------------------------------------
// Key = value text

TEST(KeyValues, ParsesCommentsBlanksTrimmingAndValuesWithEqualsAndSpaces) {
  Result<std::map<std::string, std::string>> kv = parse_key_values(
      "# a comment\n"
      "\n"
      "  learner.batch_size =   256  \n"
      "song = Für Elise = op. 59 # not a comment\r\n"
      "   # indented comment\n"
      "empty =\n"
      "a-b_c.D9=x",
      "droq.conf");
  ASSERT_TRUE(kv.ok()) << kv.status().message();
  const std::map<std::string, std::string> want = {
      {"learner.batch_size", "256"}, {"song", "Für Elise = op. 59 # not a comment"}, {"empty", ""}, {"a-b_c.D9", "x"}};
  EXPECT_EQ(*kv, want);
}

TEST(KeyValues, FormatThenParseRoundTrips) {
  const std::map<std::string, std::string> kv = {{"a", "1"}, {"b.c", "x = y z"}, {"d", ""}, {"e", "#hash"}};
  const std::string text = format_key_values(kv);
  EXPECT_EQ(text, "a = 1\nb.c = x = y z\nd = \ne = #hash\n");
  Result<std::map<std::string, std::string>> back = parse_key_values(text, "t");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(*back, kv);
}

TEST(KeyValues, ErrorsNameTheFileAndLine) {
  struct Case {
    std::string text, want;
  };
  const std::vector<Case> cases = {
      {"a = 1\n\nno equals sign\n", "cfg line 3: expected 'key = value'"},
      {"# c\nbad key = 1\n", "cfg line 2: invalid key 'bad key'"},
      {" = 1\n", "cfg line 1: invalid key ''"},
      {"k/x = 1\n", "cfg line 1: invalid key 'k/x'"},
      {"a = 1\nb = 2\na = 3\n", "cfg line 3: duplicate key 'a' (first set on line 1)"},
  };
  for (const Case& c : cases) {
    Result<std::map<std::string, std::string>> r = parse_key_values(c.text, "cfg");
    ASSERT_FALSE(r.ok()) << c.text;
    EXPECT_EQ(r.status().code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find(c.want), std::string::npos) << r.status().message();
  }
}

TEST(KeyValuesDeathTest, FormattingAValueThatCannotRoundTripIsABug) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_DEATH((void)format_key_values({{"a", "x\ny"}}), "newline");
  EXPECT_DEATH((void)format_key_values({{"bad key", "x"}}), "invalid key");
}

}  // namespace
}  // namespace pianola
