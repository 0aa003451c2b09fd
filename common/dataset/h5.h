// Small RAII handles and typed helpers over the HDF5 C API, for common/dataset only (not a public
// header of the library: shard.cpp, export.cpp and the tests' patching use it).
//
// Every helper returns a Status instead of letting HDF5 print: silence() turns off HDF5's
// automatic error printing for the calling thread (call it at every public entry point), and a
// failed call is reported with the object it was about ("/steps/state: ...") and HDF5's innermost
// message ("HDF5: truncated file: eof = 4096, ..."). Callers prepend the file name.
//
// Objects are named by absolute paths within the file ("/steps/state"); attributes by the object's
// path and the attribute's name. Thread safety: as HDF5 (thread-safe build: calls are serialised).
#pragma once

#include <cstdint>
#include <hdf5.h>
#include <string>
#include <vector>

#include "common/status.h"

namespace pianola::dataset::h5 {

// Owns one HDF5 identifier and closes it with the matching H5*close (files, groups, datasets,
// dataspaces, types, property lists, attributes). Move-only; an invalid id (< 0) owns nothing.
class Id {
 public:
  using Closer = herr_t (*)(hid_t);
  Id() = default;
  Id(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  Id(Id&& other) noexcept : id_(other.id_), closer_(other.closer_) { other.id_ = H5I_INVALID_HID; }
  Id& operator=(Id&& other) noexcept;
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  ~Id() { close(); }

  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  // Closes now; false when the close failed (for a file: its last writes did not reach the disk).
  bool close();

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer closer_ = nullptr;
};

// Turns off HDF5's automatic error printing for the calling thread (idempotent, cheap).
void silence();

// The innermost message of this thread's HDF5 error stack ("" when empty), then clears the stack.
std::string take_error();

// A Status of `code` with the message `what`, followed by " (HDF5: <innermost message>)" when
// HDF5 recorded one.
Status error(ErrorCode code, const std::string& what);

// Files. create(): truncates or creates `path` for writing. open_read(): read-only; not an HDF5
// file, truncated and damaged files are kCorrupt with HDF5's reason.
Result<Id> create_file(const std::string& path);
Result<Id> open_file(const std::string& path, bool writable);
Result<Id> create_group(hid_t file, const std::string& name);
// True when `name` (an absolute path) exists in the file as a link.
bool exists(hid_t file, const std::string& name);
// The names of the root group's members, comma-separated (for "not a pianola shard" messages).
std::string root_members(hid_t file);

// Attributes on the object at `object` (e.g. "/" or "/song"). Numbers are scalars of the
// matching standard little-endian type; strings fixed-length, NUL-padded.
template <class T>
Status write_attr(hid_t file, const std::string& object, const char* name, T value);
Status write_string_attr(hid_t file, const std::string& object, const char* name, const std::string& value);
// Reads a scalar number, converting from the stored integer or float type of the same class
// (an integer attribute for an integer T, a float one for a float T); kCorrupt otherwise.
template <class T>
Result<T> read_attr(hid_t file, const std::string& object, const char* name);
// Reads a string attribute, fixed-length or variable-length (h5py writes the latter).
Result<std::string> read_string_attr(hid_t file, const std::string& object, const char* name);
bool has_attr(hid_t file, const std::string& object, const char* name);

// How a column is stored: chunks of `chunk_rows` rows (fewer for a shorter column), shuffle and
// deflate at `deflate` (0: no compression filters), Fletcher32 per chunk. chunk_rows 0: contiguous
// and unfiltered (the benchmark's raw baseline). Empty columns are stored contiguous (a chunk
// cannot be empty).
struct Filters {
  uint64_t chunk_rows = 4096;
  int deflate = 4;
};

// Writes `rows` x `cols` values (cols 0: a 1-D dataset of `rows`) row-major from `data`.
template <class T>
Status write_column(hid_t file, const std::string& name, const T* data, uint64_t rows, uint64_t cols,
                    const Filters& filters);
// Writes rows x cols strings (values.size() == rows x max(cols, 1)), fixed-length as the longest.
Status write_string_column(hid_t file, const std::string& name, const std::vector<std::string>& values, uint64_t rows,
                           uint64_t cols, const Filters& filters);

// The shape of the dataset `name`: rank 1 gives {rows, 0}; rank 2 {rows, cols}.
struct Shape {
  uint64_t rows = 0;
  uint64_t cols = 0;
};
Result<Shape> shape(hid_t file, const std::string& name);

// `rows` for read_column when any number of rows is fine.
inline constexpr uint64_t kAnyRows = ~uint64_t{0};

// Reads the whole dataset `name`, which must be of T's class (integer or float), of rank 1 when
// cols == 0 or rank 2 with `cols` columns, and of `rows` rows; every mismatch is kCorrupt naming
// the dataset, what was found and what was expected (`rows_why` says where `rows` comes from).
template <class T>
Result<std::vector<T>> read_column(hid_t file, const std::string& name, uint64_t rows, uint64_t cols,
                                   const std::string& rows_why);
// The same for a fixed-length string dataset; trailing NULs are stripped.
Result<std::vector<std::string>> read_string_column(hid_t file, const std::string& name, uint64_t rows, uint64_t cols,
                                                    const std::string& rows_why);

}  // namespace pianola::dataset::h5
