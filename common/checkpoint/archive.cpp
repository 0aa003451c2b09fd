#include "common/checkpoint/archive.h"

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <optional>
#include <set>
#include <string_view>
#include <sys/stat.h>
#include <system_error>
#include <unistd.h>
#include <utility>

#include "common/sha256.h"

namespace pianola {
namespace {

constexpr char kMagic[8] = {'P', 'N', 'L', 'A', 'R', 'C', 'H', '1'};
constexpr size_t kHashBytes = 32;

// ---------------------------------------------------------------------------------------------
// Key = value text.

bool is_key_char(char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '.' || c == '-';
}

bool valid_key(const std::string& k) { return !k.empty() && std::all_of(k.begin(), k.end(), is_key_char); }

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

std::string trim(std::string_view s) {
  size_t b = 0, e = s.size();
  while (b < e && is_space(s[b])) ++b;
  while (e > b && is_space(s[e - 1])) --e;
  return std::string(s.substr(b, e - b));
}

bool valid_value(const std::string& v) {
  if (v.find_first_of("\n\r") != std::string::npos) return false;
  return trim(v) == v;
}

// Parses into (key, value, line) in file order; checks syntax and uniqueness.
struct KvLine {
  std::string key, value;
  int line;
};

Result<std::vector<KvLine>> parse_kv_lines(std::string_view text, const std::string& what) {
  std::vector<KvLine> out;
  std::map<std::string, int> seen;
  int line_no = 0;
  size_t pos = 0;
  while (pos < text.size()) {
    size_t nl = text.find('\n', pos);
    if (nl == std::string_view::npos) nl = text.size();
    const std::string_view raw = text.substr(pos, nl - pos);
    pos = nl + 1;
    ++line_no;
    const std::string line = trim(raw);
    if (line.empty() || line[0] == '#') continue;
    const size_t eq = line.find('=');
    const std::string where = what + " line " + std::to_string(line_no) + ": ";
    if (eq == std::string::npos) {
      return invalid_argument(where + "expected 'key = value', got '" + line + "'; add '=' or start the line with '#'");
    }
    std::string key = trim(std::string_view(line).substr(0, eq));
    std::string value = trim(std::string_view(line).substr(eq + 1));
    if (!valid_key(key)) {
      return invalid_argument(where + "invalid key '" + key +
                              "'; keys are non-empty and use only letters, digits, '_', '.' and '-'");
    }
    const auto [it, inserted] = seen.emplace(key, line_no);
    if (!inserted) {
      return invalid_argument(where + "duplicate key '" + key + "' (first set on line " + std::to_string(it->second) +
                              "); keep one of them");
    }
    out.push_back({std::move(key), std::move(value), line_no});
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Little-endian encoding.

void put_u8(std::vector<uint8_t>& out, uint8_t v) { out.push_back(v); }
void put_u16(std::vector<uint8_t>& out, uint16_t v) {
  out.push_back(static_cast<uint8_t>(v));
  out.push_back(static_cast<uint8_t>(v >> 8));
}
void put_u32(std::vector<uint8_t>& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<uint8_t>(v >> (8 * i)));
}
void put_bytes(std::vector<uint8_t>& out, const void* p, size_t n) {
  const auto* b = static_cast<const uint8_t*>(p);
  out.insert(out.end(), b, b + n);
}

void put_floats(std::vector<uint8_t>& out, const std::vector<float>& v) {
  if constexpr (std::endian::native == std::endian::little) {
    put_bytes(out, v.data(), v.size() * sizeof(float));
  } else {
    for (float f : v) put_u32(out, std::bit_cast<uint32_t>(f));
  }
}

// Number of elements of `shape`, or nullopt if it overflows `limit`.
std::optional<uint64_t> element_count(std::span<const uint32_t> shape, uint64_t limit) {
  uint64_t n = 1;
  for (uint32_t d : shape) {
    if (d == 0) return 0;  // the product is 0 regardless of the other dims
  }
  for (uint32_t d : shape) {
    if (n > limit / d) return std::nullopt;
    n *= d;
  }
  return n;
}

// ---------------------------------------------------------------------------------------------
// Bounds-checked decoding. Every read is checked against the remaining bytes first, so nothing is
// allocated for a length the input cannot back.

class Reader {
 public:
  // `bytes`: the content to parse; `file_size`: the whole file's, for messages.
  Reader(std::span<const uint8_t> bytes, size_t file_size, const std::string& what)
      : b_(bytes), file_size_(file_size), what_(what) {}

  size_t offset() const { return off_; }
  size_t remaining() const { return b_.size() - off_; }
  // Whether a failure so far was for want of bytes (cut short, or a damaged length field).
  bool truncated() const { return truncated_; }

  // Fails unless `n` more bytes are present; `field` names what needs them.
  Status need(uint64_t n, const std::string& field) {
    if (n <= remaining()) return Status::success();
    return short_by(field, std::to_string(n - remaining()) + " more bytes");
  }
  // The truncation error for `field` at the current offset, which needs `missing`.
  Status short_by(const std::string& field, const std::string& missing) {
    truncated_ = true;
    return corrupt(what_ + ": truncated at byte " + std::to_string(file_size_) + " (reading " + field + " at byte " +
                   std::to_string(off_) + ": " + missing +
                   " needed); the file is incomplete or damaged — pull or copy it again");
  }
  uint8_t u8() { return b_[off_++]; }
  uint16_t u16() {
    const uint16_t v = static_cast<uint16_t>(b_[off_] | (b_[off_ + 1] << 8));
    off_ += 2;
    return v;
  }
  uint32_t u32() {
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= uint32_t{b_[off_ + i]} << (8 * i);
    off_ += 4;
    return v;
  }
  std::span<const uint8_t> take(size_t n) {
    const auto s = b_.subspan(off_, n);
    off_ += n;
    return s;
  }

 private:
  std::span<const uint8_t> b_;
  size_t file_size_;
  const std::string& what_;
  size_t off_ = 0;
  bool truncated_ = false;
};

std::string hex(std::span<const uint8_t> d) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string s;
  for (uint8_t c : d) {
    s.push_back(kHex[c >> 4]);
    s.push_back(kHex[c & 0xf]);
  }
  return s;
}

// `s` with bytes outside printable ASCII shown as '?', for names read from possibly damaged files.
std::string printable(std::string_view s) {
  std::string out(s);
  for (char& c : out) {
    if (c < 0x20 || c > 0x7e) c = '?';
  }
  return out;
}

// Parses the structure of `content` (everything before the trailing hash) into `out`.
Status parse_structure(Reader& r, const std::string& what, Archive& out) {
  PIANOLA_RETURN_IF_ERROR(r.need(sizeof(kMagic), "the magic \"PNLARCH1\""));
  if (std::memcmp(r.take(sizeof(kMagic)).data(), kMagic, sizeof(kMagic)) != 0) {
    return corrupt(what +
                   ": not a pianola archive (byte 0 does not start with \"PNLARCH1\"); check that the path "
                   "names a checkpoint or policy file");
  }
  PIANOLA_RETURN_IF_ERROR(r.need(4, "the metadata length"));
  const uint32_t meta_bytes = r.u32();
  PIANOLA_RETURN_IF_ERROR(r.need(meta_bytes, "the metadata text (" + std::to_string(meta_bytes) + " bytes)"));
  const size_t meta_offset = r.offset();
  const auto meta = r.take(meta_bytes);
  const std::string_view meta_text(reinterpret_cast<const char*>(meta.data()), meta.size());
  {
    Result<std::vector<KvLine>> lines =
        parse_kv_lines(meta_text, what + " metadata (at byte " + std::to_string(meta_offset) + ")");
    if (!lines.ok()) return corrupt(lines.status().message() + "; the file is damaged — pull or copy it again");
    for (size_t i = 0; i < lines->size(); ++i) {
      const KvLine& kv = (*lines)[i];
      if (i > 0 && !((*lines)[i - 1].key < kv.key)) {
        return corrupt(what + ": metadata (at byte " + std::to_string(meta_offset) + ") line " +
                       std::to_string(kv.line) + ": key '" + kv.key + "' is out of order (keys must be sorted); " +
                       "the file was not written by encode_archive or is damaged");
      }
      out.metadata.emplace(kv.key, kv.value);
    }
  }

  PIANOLA_RETURN_IF_ERROR(r.need(4, "the tensor count"));
  const uint32_t count = r.u32();
  // Each tensor takes at least 3 bytes (name length, rank), which bounds the reservation.
  out.tensors.reserve(std::min<size_t>(count, r.remaining() / 3));
  std::set<std::string_view> names;  // views into `content`, which outlives the loop
  for (uint32_t i = 0; i < count; ++i) {
    const std::string index = "tensor " + std::to_string(i) + " of " + std::to_string(count);
    PIANOLA_RETURN_IF_ERROR(r.need(2, index + " (name length)"));
    const uint16_t name_bytes = r.u16();
    PIANOLA_RETURN_IF_ERROR(r.need(name_bytes, index + " (name)"));
    const auto name_span = r.take(name_bytes);
    Tensor t;
    t.name.assign(reinterpret_cast<const char*>(name_span.data()), name_span.size());
    const std::string label = "tensor '" + printable(t.name) + "'";
    PIANOLA_RETURN_IF_ERROR(r.need(1, label + " (rank)"));
    const uint8_t rank = r.u8();
    PIANOLA_RETURN_IF_ERROR(r.need(uint64_t{rank} * 4, label + " (" + std::to_string(rank) + " dims)"));
    t.shape.resize(rank);
    for (uint32_t& d : t.shape) d = r.u32();
    const size_t values_offset = r.offset();
    const std::optional<uint64_t> n = element_count(t.shape, r.remaining() / sizeof(float) + 1);
    if (!n) return r.short_by(label + " values", "more bytes than the file has");
    PIANOLA_RETURN_IF_ERROR(r.need(*n * sizeof(float), label + " values"));
    const auto vals = r.take(static_cast<size_t>(*n) * sizeof(float));
    t.values.resize(static_cast<size_t>(*n));
    if constexpr (std::endian::native == std::endian::little) {
      if (!vals.empty()) std::memcpy(t.values.data(), vals.data(), vals.size());
    } else {
      for (size_t k = 0; k < t.values.size(); ++k) {
        uint32_t u = 0;
        for (int j = 0; j < 4; ++j) u |= uint32_t{vals[4 * k + j]} << (8 * j);
        t.values[k] = std::bit_cast<float>(u);
      }
    }
    if (!names.emplace(reinterpret_cast<const char*>(name_span.data()), name_span.size()).second) {
      return corrupt(what + ": tensor name '" + printable(t.name) + "' appears twice (second at byte " +
                     std::to_string(values_offset) + "); the file was not written by encode_archive or is damaged");
    }
    out.tensors.push_back(std::move(t));
  }
  if (r.remaining() != 0) {
    return corrupt(what + ": " + std::to_string(r.remaining()) + " unexpected bytes after the last tensor (at byte " +
                   std::to_string(r.offset()) + "); the file is damaged — pull or copy it again");
  }
  return Status::success();
}

// As parse_structure; // Sets `truncated` when the failure is that the structure needs more bytes than `content` has.
Status parse_content(std::span<const uint8_t> content, size_t file_size, const std::string& what, Archive& out,
                     bool& truncated) {
  Reader r(content, file_size, what);
  Status st = parse_structure(r, what, out);
  truncated = r.truncated();
  return st;
}

std::string errno_text(int err) { return std::error_code(err, std::generic_category()).message(); }

Status errno_status(int err, const std::string& message) {
  std::string m = message + ": " + errno_text(err);
  if (err == ENOENT || err == ENOTDIR) return not_found(std::move(m));
  return internal_error(std::move(m));
}

std::string dir_of(const std::string& path) {
  const size_t slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

// Closes `fd` on scope exit unless released.
class Fd {
 public:
  explicit Fd(int fd) : fd_(fd) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  int get() const { return fd_; }
  // Closes now and returns close()'s errno (0 on success).
  int close() {
    const int r = ::close(fd_);
    fd_ = -1;
    return r == 0 ? 0 : errno;
  }

 private:
  int fd_;
};

}  // namespace

// ---------------------------------------------------------------------------------------------

const Tensor* Archive::find(const std::string& name) const {
  for (const Tensor& t : tensors) {
    if (t.name == name) return &t;
  }
  return nullptr;
}

Result<std::string> Archive::get(const std::string& key, const std::string& what) const {
  const auto it = metadata.find(key);
  if (it != metadata.end()) return it->second;
  return not_found(what + ": metadata has no key '" + key + "'; the file was written by an older or different " +
                   "writer — rewrite it with a current pianola");
}

std::vector<uint8_t> encode_archive(const Archive& archive) {
  const std::string meta = format_key_values(archive.metadata);
  PIANOLA_CHECK(meta.size() <= UINT32_MAX, "metadata too large for an archive");
  PIANOLA_CHECK(archive.tensors.size() <= UINT32_MAX, "too many tensors for an archive");
  size_t total = sizeof(kMagic) + 4 + meta.size() + 4 + kHashBytes;
  for (const Tensor& t : archive.tensors) total += 2 + t.name.size() + 1 + 4 * t.shape.size() + 4 * t.values.size();
  std::vector<uint8_t> out;
  out.reserve(total);
  put_bytes(out, kMagic, sizeof(kMagic));
  put_u32(out, static_cast<uint32_t>(meta.size()));
  put_bytes(out, meta.data(), meta.size());
  put_u32(out, static_cast<uint32_t>(archive.tensors.size()));
  for (size_t i = 0; i < archive.tensors.size(); ++i) {
    const Tensor& t = archive.tensors[i];
    PIANOLA_CHECK(t.name.size() <= UINT16_MAX, "tensor name longer than 65535 bytes");
    PIANOLA_CHECK(t.shape.size() <= UINT8_MAX, "tensor rank above 255");
    const std::optional<uint64_t> n = element_count(t.shape, UINT64_MAX);
    PIANOLA_CHECK(n && *n == t.values.size(), "tensor values do not match its shape");
    for (size_t j = 0; j < i; ++j) PIANOLA_CHECK(archive.tensors[j].name != t.name, "duplicate tensor name");
    put_u16(out, static_cast<uint16_t>(t.name.size()));
    put_bytes(out, t.name.data(), t.name.size());
    put_u8(out, static_cast<uint8_t>(t.shape.size()));
    for (uint32_t d : t.shape) put_u32(out, d);
    put_floats(out, t.values);
  }
  Sha256 h;
  h.update(out);
  const std::array<uint8_t, 32> digest = h.finish();
  put_bytes(out, digest.data(), digest.size());
  return out;
}

Result<Archive> decode_archive(std::span<const uint8_t> bytes, const std::string& what) {
  // Both the hash and the structure are checked, so a truncated file is reported as truncated (with
  // what is missing) rather than as a bare hash mismatch, and other damage as a hash mismatch.
  if (!bytes.empty() && std::memcmp(bytes.data(), kMagic, std::min(bytes.size(), sizeof(kMagic))) != 0) {
    return corrupt(what +
                   ": not a pianola archive (it does not start with \"PNLARCH1\"); check that the path names "
                   "a checkpoint or policy file");
  }
  const bool has_hash = bytes.size() >= sizeof(kMagic) + kHashBytes;
  const size_t content_size = has_hash ? bytes.size() - kHashBytes : bytes.size();
  const auto content = bytes.first(content_size);
  bool hash_ok = false;
  std::string stored, computed;
  if (has_hash) {
    Sha256 h;
    h.update(content);
    const std::array<uint8_t, 32> digest = h.finish();
    hash_ok = std::memcmp(digest.data(), bytes.data() + content_size, kHashBytes) == 0;
    stored = hex(bytes.subspan(content_size));
    computed = hex(digest);
  }
  Archive a;
  bool truncated = false;
  const Status parsed = parse_content(content, bytes.size(), what, a, truncated);
  if (hash_ok) {
    // Intact bytes, so a structural failure is a writer bug, not damage in transit.
    if (!parsed.ok()) return corrupt(parsed.message() + " (the SHA-256 matches: the writer is broken)");
    return a;
  }
  if (!parsed.ok() && truncated) {
    // Either cut short or a damaged length field; both read as "missing bytes", and both mean
    // "fetch it again". Any other damage is reported as the hash mismatch it is.
    return parsed;
  }
  // The hash is wrong or missing.
  if (!has_hash) {
    return corrupt(what + ": truncated at byte " + std::to_string(bytes.size()) + " (the trailing SHA-256 needs " +
                   std::to_string(kHashBytes) + " bytes); the file is incomplete — pull or copy it again");
  }
  return corrupt(what + ": content (bytes 0.." + std::to_string(content_size) +
                 ") does not match its SHA-256 (stored " + stored + ", computed " + computed +
                 "); the file is corrupt — pull or copy it again");
}

Status write_file_atomic(const std::string& path, std::span<const uint8_t> bytes) {
  const std::string dir = dir_of(path);
  const size_t slash = path.rfind('/');
  const std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  if (base.empty()) return invalid_argument("writing '" + path + "': the path names a directory, not a file");
  std::string tmp = path.substr(0, slash == std::string::npos ? 0 : slash + 1) + "." + base + ".tmp.XXXXXX";
  std::vector<char> tmpl(tmp.begin(), tmp.end());
  tmpl.push_back('\0');
  const int raw_fd = ::mkostemp(tmpl.data(), O_CLOEXEC);
  if (raw_fd < 0) {
    const int err = errno;
    return errno_status(err, "writing " + path + ": cannot create a temporary file in " + dir +
                                 " (check that the directory exists and is writable)");
  }
  tmp.assign(tmpl.data());
  Fd fd(raw_fd);
  auto fail = [&](int err, const std::string& step) {
    ::unlink(tmp.c_str());
    return errno_status(err, "writing " + path + ": " + step + " " + tmp);
  };
  if (::fchmod(fd.get(), 0644) != 0) return fail(errno, "cannot set permissions of");
  const uint8_t* p = bytes.data();
  size_t left = bytes.size();
  while (left > 0) {
    const ssize_t w = ::write(fd.get(), p, left);
    if (w < 0) {
      if (errno == EINTR) continue;
      return fail(errno, "cannot write");
    }
    p += w;
    left -= static_cast<size_t>(w);
  }
  if (::fsync(fd.get()) != 0) return fail(errno, "cannot fsync");
  if (const int err = fd.close(); err != 0) return fail(err, "cannot close");
  if (::rename(tmp.c_str(), path.c_str()) != 0) return fail(errno, "cannot rename onto it");
  Fd dfd(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (dfd.get() < 0) return errno_status(errno, "writing " + path + ": cannot open directory " + dir + " to fsync it");
  if (::fsync(dfd.get()) != 0) return errno_status(errno, "writing " + path + ": cannot fsync directory " + dir);
  return Status::success();
}

Result<std::vector<uint8_t>> read_file(const std::string& path) {
  Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0) return errno_status(errno, "reading " + path);
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) return errno_status(errno, "reading " + path + ": cannot stat");
  if (S_ISDIR(st.st_mode)) return invalid_argument("reading " + path + ": it is a directory, not a file");
  std::vector<uint8_t> out;
  if (S_ISREG(st.st_mode) && st.st_size > 0) out.reserve(static_cast<size_t>(st.st_size));
  std::array<uint8_t, 1 << 16> buf;
  for (;;) {
    const ssize_t r = ::read(fd.get(), buf.data(), buf.size());
    if (r < 0) {
      if (errno == EINTR) continue;
      return errno_status(errno, "reading " + path);
    }
    if (r == 0) break;
    out.insert(out.end(), buf.begin(), buf.begin() + r);
  }
  return out;
}

Result<std::map<std::string, std::string>> parse_key_values(const std::string& text, const std::string& what) {
  Result<std::vector<KvLine>> lines = parse_kv_lines(text, what);
  if (!lines.ok()) return lines.status();
  std::map<std::string, std::string> out;
  for (KvLine& kv : *lines) out.emplace(std::move(kv.key), std::move(kv.value));
  return out;
}

std::string format_key_values(const std::map<std::string, std::string>& kv) {
  std::string out;
  for (const auto& [k, v] : kv) {
    PIANOLA_CHECK(valid_key(k), "key = value: invalid key (use letters, digits, '_', '.', '-')");
    PIANOLA_CHECK(valid_value(v), "key = value: value has a newline or leading/trailing spaces");
    out += k;
    out += " = ";
    out += v;
    out += '\n';
  }
  return out;
}

}  // namespace pianola
