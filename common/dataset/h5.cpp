#include "common/dataset/h5.h"

#include <algorithm>
#include <cstring>

namespace pianola::dataset::h5 {
namespace {

// The largest dataset a reader allocates (a damaged size field must not exhaust the memory).
constexpr uint64_t kMaxDatasetBytes = uint64_t{64} << 30;

template <class T>
struct Type;
template <>
struct Type<float> {
  static hid_t file() { return H5T_IEEE_F32LE; }
  static hid_t mem() { return H5T_NATIVE_FLOAT; }
  static constexpr H5T_class_t kClass = H5T_FLOAT;
};
template <>
struct Type<double> {
  static hid_t file() { return H5T_IEEE_F64LE; }
  static hid_t mem() { return H5T_NATIVE_DOUBLE; }
  static constexpr H5T_class_t kClass = H5T_FLOAT;
};
template <>
struct Type<uint8_t> {
  static hid_t file() { return H5T_STD_U8LE; }
  static hid_t mem() { return H5T_NATIVE_UINT8; }
  static constexpr H5T_class_t kClass = H5T_INTEGER;
};
template <>
struct Type<uint32_t> {
  static hid_t file() { return H5T_STD_U32LE; }
  static hid_t mem() { return H5T_NATIVE_UINT32; }
  static constexpr H5T_class_t kClass = H5T_INTEGER;
};
template <>
struct Type<uint64_t> {
  static hid_t file() { return H5T_STD_U64LE; }
  static hid_t mem() { return H5T_NATIVE_UINT64; }
  static constexpr H5T_class_t kClass = H5T_INTEGER;
};
template <>
struct Type<int64_t> {
  static hid_t file() { return H5T_STD_I64LE; }
  static hid_t mem() { return H5T_NATIVE_INT64; }
  static constexpr H5T_class_t kClass = H5T_INTEGER;
};

const char* class_name(H5T_class_t c) {
  switch (c) {
    case H5T_INTEGER:
      return "integer";
    case H5T_FLOAT:
      return "float";
    case H5T_STRING:
      return "string";
    case H5T_COMPOUND:
      return "compound";
    default:
      return "other";
  }
}

herr_t innermost(unsigned n, const H5E_error2_t* e, void* data) {
  auto* out = static_cast<std::string*>(data);
  if (n == 0 && e != nullptr && e->desc != nullptr) *out = e->desc;
  return 0;
}

std::string attr_where(const std::string& object, const char* name) {
  return "attribute '" + std::string(name) + "' of " + object;
}

// A fixed-length, NUL-padded string type of `size` bytes (at least 1).
Result<Id> string_type(size_t size) {
  Id t(H5Tcopy(H5T_C_S1), H5Tclose);
  if (!t.valid() || H5Tset_size(t.get(), std::max<size_t>(size, 1)) < 0 || H5Tset_strpad(t.get(), H5T_STR_NULLPAD) < 0)
    return error(ErrorCode::kInternal, "cannot make a string type");
  return t;
}

Result<Id> open_attr(hid_t file, const std::string& object, const char* name) {
  if (!has_attr(file, object, name)) return corrupt(object + " has no attribute '" + name + "'");
  Id a(H5Aopen_by_name(file, object.c_str(), name, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (!a.valid()) return error(ErrorCode::kCorrupt, "cannot open " + attr_where(object, name));
  return a;
}

Result<Id> open_dataset(hid_t file, const std::string& name) {
  if (!exists(file, name)) return corrupt("missing dataset " + name);
  Id d(H5Dopen2(file, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!d.valid()) return error(ErrorCode::kCorrupt, "cannot open dataset " + name);
  return d;
}

// The dataset creation properties of a column of `rows` x `cols` (cols 0: 1-D).
Result<Id> column_properties(uint64_t rows, uint64_t cols, const Filters& f) {
  Id dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  if (!dcpl.valid()) return error(ErrorCode::kInternal, "cannot make dataset properties");
  if (rows == 0 || f.chunk_rows == 0) return dcpl;  // contiguous
  const hsize_t chunk[2] = {std::min<uint64_t>(rows, f.chunk_rows), cols};
  bool ok = H5Pset_chunk(dcpl.get(), cols ? 2 : 1, chunk) >= 0;
  if (f.deflate > 0) ok = ok && H5Pset_shuffle(dcpl.get()) >= 0 && H5Pset_deflate(dcpl.get(), f.deflate) >= 0;
  ok = ok && H5Pset_fletcher32(dcpl.get()) >= 0;
  if (!ok) return error(ErrorCode::kInternal, "cannot set chunking and filters");
  return dcpl;
}

Result<Id> create_dataset(hid_t file, const std::string& name, hid_t type, uint64_t rows, uint64_t cols,
                          const Filters& filters) {
  const hsize_t dims[2] = {rows, cols};
  Id space(H5Screate_simple(cols ? 2 : 1, dims, nullptr), H5Sclose);
  auto dcpl = column_properties(rows, cols, filters);
  if (!dcpl.ok()) return dcpl.status().with_context(name);
  if (!space.valid()) return error(ErrorCode::kInternal, name + ": cannot make a dataspace");
  Id ds(H5Dcreate2(file, name.c_str(), type, space.get(), H5P_DEFAULT, dcpl->get(), H5P_DEFAULT), H5Dclose);
  if (!ds.valid()) return error(ErrorCode::kInternal, "cannot create dataset " + name);
  return ds;
}

// Checks class, rank, rows and cols of an open dataset against what the reader expects; its shape.
Result<Shape> check_dataset(hid_t ds, const std::string& name, H5T_class_t want, uint64_t rows, uint64_t cols,
                            const std::string& rows_why, size_t elem_bytes) {
  Id type(H5Dget_type(ds), H5Tclose);
  if (!type.valid()) return error(ErrorCode::kCorrupt, "cannot read the type of " + name);
  const H5T_class_t got = H5Tget_class(type.get());
  if (got != want)
    return corrupt(name + " holds " + class_name(got) + " values; this format stores " + class_name(want) + " there");
  Id space(H5Dget_space(ds), H5Sclose);
  const int rank = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
  hsize_t dims[2] = {0, 0};
  if (rank != (cols ? 2 : 1) || H5Sget_simple_extent_dims(space.get(), dims, nullptr) < 0)
    return corrupt(name + " has rank " + std::to_string(rank) + "; expected " + (cols ? "2" : "1"));
  if (cols && dims[1] != cols)
    return corrupt(name + " has " + std::to_string(dims[1]) + " columns; expected " + std::to_string(cols));
  if (rows != kAnyRows && dims[0] != rows)
    return corrupt(name + " has " + std::to_string(dims[0]) + " rows; expected " + std::to_string(rows) + " (" +
                   rows_why + ")");
  if (dims[0] * std::max<uint64_t>(cols, 1) * elem_bytes > kMaxDatasetBytes)
    return corrupt(name + " claims " + std::to_string(dims[0]) + " rows, more than any shard holds");
  return Shape{dims[0], cols};
}

}  // namespace

Id& Id::operator=(Id&& other) noexcept {
  if (this != &other) {
    close();
    id_ = other.id_;
    closer_ = other.closer_;
    other.id_ = H5I_INVALID_HID;
  }
  return *this;
}

bool Id::close() {
  if (id_ < 0) return true;
  const herr_t r = closer_(id_);
  id_ = H5I_INVALID_HID;
  return r >= 0;
}

void silence() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

std::string take_error() {
  std::string message;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, &innermost, &message);
  H5Eclear2(H5E_DEFAULT);
  return message;
}

Status error(ErrorCode code, const std::string& what) {
  const std::string hdf5 = take_error();
  return {code, hdf5.empty() ? what : what + " (HDF5: " + hdf5 + ")"};
}

Result<Id> create_file(const std::string& path) {
  // Format bounds 1.8: any HDF5 from 1.8 on reads the file, and object headers carry checksums.
  Id fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (!fapl.valid() || H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V18, H5F_LIBVER_V18) < 0)
    return error(ErrorCode::kInternal, "cannot make file access properties");
  Id f(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), H5Fclose);
  if (!f.valid()) return error(ErrorCode::kInternal, "cannot create the HDF5 file");
  return f;
}

Result<Id> open_file(const std::string& path, bool writable) {
  const htri_t is = H5Fis_hdf5(path.c_str());
  if (is == 0) {
    take_error();
    return corrupt("not an HDF5 file (no HDF5 signature); a shard is written by pianola's dataset writer");
  }
  if (is < 0) return error(ErrorCode::kCorrupt, "cannot read the file as HDF5");
  Id f(H5Fopen(path.c_str(), writable ? H5F_ACC_RDWR : H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!f.valid())
    return error(ErrorCode::kCorrupt,
                 "cannot open the HDF5 file: it is truncated or damaged (copy it again, or drop it; shards are "
                 "written whole, so a cut file was damaged after it was written)");
  return f;
}

Result<Id> create_group(hid_t file, const std::string& name) {
  Id g(H5Gcreate2(file, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  if (!g.valid()) return error(ErrorCode::kInternal, "cannot create group " + name);
  return g;
}

bool exists(hid_t file, const std::string& name) {
  // H5Lexists fails (rather than saying no) when an intermediate group is missing: test each prefix.
  for (size_t pos = name.find('/', 1);; pos = name.find('/', pos + 1)) {
    const std::string prefix = name.substr(0, pos);
    if (H5Lexists(file, prefix.c_str(), H5P_DEFAULT) <= 0) {
      take_error();
      return false;
    }
    if (pos == std::string::npos) return true;
  }
}

std::string root_members(hid_t file) {
  std::string names;
  auto add = [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
    auto* out = static_cast<std::string*>(data);
    *out += (out->empty() ? "" : ", ") + std::string(name);
    return out->size() > 200 ? 1 : 0;
  };
  hsize_t index = 0;
  H5Literate(file, H5_INDEX_NAME, H5_ITER_INC, &index, add, &names);
  take_error();
  return names.empty() ? "nothing" : names;
}

bool has_attr(hid_t file, const std::string& object, const char* name) {
  if (object != "/" && !exists(file, object)) return false;
  const htri_t r = H5Aexists_by_name(file, object.c_str(), name, H5P_DEFAULT);
  if (r < 0) take_error();
  return r > 0;
}

template <class T>
Status write_attr(hid_t file, const std::string& object, const char* name, T value) {
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id a(H5Acreate_by_name(file, object.c_str(), name, Type<T>::file(), space.get(), H5P_DEFAULT, H5P_DEFAULT,
                         H5P_DEFAULT),
       H5Aclose);
  if (!a.valid() || H5Awrite(a.get(), Type<T>::mem(), &value) < 0)
    return error(ErrorCode::kInternal, "cannot write " + attr_where(object, name));
  return Status::success();
}

Status write_string_attr(hid_t file, const std::string& object, const char* name, const std::string& value) {
  auto type = string_type(value.size());
  if (!type.ok()) return type.status();
  std::string padded = value;
  padded.resize(std::max<size_t>(value.size(), 1), '\0');
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id a(H5Acreate_by_name(file, object.c_str(), name, type->get(), space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
       H5Aclose);
  if (!a.valid() || H5Awrite(a.get(), type->get(), padded.data()) < 0)
    return error(ErrorCode::kInternal, "cannot write " + attr_where(object, name));
  return Status::success();
}

template <class T>
Result<T> read_attr(hid_t file, const std::string& object, const char* name) {
  auto a = open_attr(file, object, name);
  if (!a.ok()) return a.status();
  Id type(H5Aget_type(a->get()), H5Tclose);
  Id space(H5Aget_space(a->get()), H5Sclose);
  const H5T_class_t got = type.valid() ? H5Tget_class(type.get()) : H5T_NO_CLASS;
  if (got != Type<T>::kClass)
    return corrupt(attr_where(object, name) + " is " + class_name(got) + "; expected " + class_name(Type<T>::kClass));
  if (!space.valid() || H5Sget_simple_extent_npoints(space.get()) != 1)
    return corrupt(attr_where(object, name) + " is not a single value");
  T value{};
  if (H5Aread(a->get(), Type<T>::mem(), &value) < 0)
    return error(ErrorCode::kCorrupt, "cannot read " + attr_where(object, name));
  return value;
}

Result<std::string> read_string_attr(hid_t file, const std::string& object, const char* name) {
  auto a = open_attr(file, object, name);
  if (!a.ok()) return a.status();
  Id type(H5Aget_type(a->get()), H5Tclose);
  Id space(H5Aget_space(a->get()), H5Sclose);
  if (!type.valid() || H5Tget_class(type.get()) != H5T_STRING)
    return corrupt(attr_where(object, name) + " is not a string");
  if (!space.valid() || H5Sget_simple_extent_npoints(space.get()) != 1)
    return corrupt(attr_where(object, name) + " is not a single string");
  if (H5Tis_variable_str(type.get()) > 0) {
    Id mem(H5Tcopy(H5T_C_S1), H5Tclose);
    char* text = nullptr;
    if (H5Tset_size(mem.get(), H5T_VARIABLE) < 0 || H5Aread(a->get(), mem.get(), &text) < 0)
      return error(ErrorCode::kCorrupt, "cannot read " + attr_where(object, name));
    std::string out = text ? text : "";
    H5Dvlen_reclaim(mem.get(), space.get(), H5P_DEFAULT, &text);
    return out;
  }
  const size_t size = H5Tget_size(type.get());
  std::string buf(size, '\0');
  if (size == 0 || H5Aread(a->get(), type.get(), buf.data()) < 0)
    return error(ErrorCode::kCorrupt, "cannot read " + attr_where(object, name));
  return buf.substr(0, strnlen(buf.data(), size));
}

template <class T>
Status write_column(hid_t file, const std::string& name, const T* data, uint64_t rows, uint64_t cols,
                    const Filters& filters) {
  auto ds = create_dataset(file, name, Type<T>::file(), rows, cols, filters);
  if (!ds.ok()) return ds.status();
  if (rows > 0 && H5Dwrite(ds->get(), Type<T>::mem(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
    return error(ErrorCode::kInternal, "cannot write dataset " + name);
  return Status::success();
}

Status write_string_column(hid_t file, const std::string& name, const std::vector<std::string>& values, uint64_t rows,
                           uint64_t cols, const Filters& filters) {
  PIANOLA_CHECK(values.size() == rows * std::max<uint64_t>(cols, 1));
  size_t width = 1;
  for (const auto& v : values) width = std::max(width, v.size());
  auto type = string_type(width);
  if (!type.ok()) return type.status();
  std::vector<char> buf(values.size() * width, '\0');
  for (size_t i = 0; i < values.size(); ++i) std::memcpy(buf.data() + i * width, values[i].data(), values[i].size());
  auto ds = create_dataset(file, name, type->get(), rows, cols, filters);
  if (!ds.ok()) return ds.status();
  if (rows > 0 && H5Dwrite(ds->get(), type->get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) < 0)
    return error(ErrorCode::kInternal, "cannot write dataset " + name);
  return Status::success();
}

Result<Shape> shape(hid_t file, const std::string& name) {
  auto ds = open_dataset(file, name);
  if (!ds.ok()) return ds.status();
  Id space(H5Dget_space(ds->get()), H5Sclose);
  const int rank = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
  hsize_t dims[2] = {0, 0};
  if (rank < 1 || rank > 2 || H5Sget_simple_extent_dims(space.get(), dims, nullptr) < 0)
    return error(ErrorCode::kCorrupt, name + " is not a 1-D or 2-D dataset");
  return Shape{dims[0], rank == 2 ? dims[1] : 0};
}

template <class T>
Result<std::vector<T>> read_column(hid_t file, const std::string& name, uint64_t rows, uint64_t cols,
                                   const std::string& rows_why) {
  auto ds = open_dataset(file, name);
  if (!ds.ok()) return ds.status();
  auto s = check_dataset(ds->get(), name, Type<T>::kClass, rows, cols, rows_why, sizeof(T));
  if (!s.ok()) return s.status();
  std::vector<T> out(s->rows * std::max<uint64_t>(cols, 1));
  if (!out.empty() && H5Dread(ds->get(), Type<T>::mem(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0)
    return error(ErrorCode::kCorrupt, "cannot read dataset " + name + " (the file is damaged)");
  return out;
}

Result<std::vector<std::string>> read_string_column(hid_t file, const std::string& name, uint64_t rows, uint64_t cols,
                                                    const std::string& rows_why) {
  auto ds = open_dataset(file, name);
  if (!ds.ok()) return ds.status();
  auto s = check_dataset(ds->get(), name, H5T_STRING, rows, cols, rows_why, 1);
  if (!s.ok()) return s.status();
  Id type(H5Dget_type(ds->get()), H5Tclose);
  if (H5Tis_variable_str(type.get()) > 0)
    return corrupt(name + " holds variable-length strings; this format's are fixed");
  const size_t width = H5Tget_size(type.get());
  const size_t count = s->rows * std::max<uint64_t>(cols, 1);
  std::vector<char> buf(count * width);
  if (!buf.empty() && H5Dread(ds->get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) < 0)
    return error(ErrorCode::kCorrupt, "cannot read dataset " + name + " (the file is damaged)");
  std::vector<std::string> out(count);
  for (size_t i = 0; i < count; ++i) out[i].assign(buf.data() + i * width, strnlen(buf.data() + i * width, width));
  return out;
}

#define PIANOLA_H5_INSTANTIATE(T)                                                                           \
  template Status write_attr<T>(hid_t, const std::string&, const char*, T);                                 \
  template Result<T> read_attr<T>(hid_t, const std::string&, const char*);                                  \
  template Status write_column<T>(hid_t, const std::string&, const T*, uint64_t, uint64_t, const Filters&); \
  template Result<std::vector<T>> read_column<T>(hid_t, const std::string&, uint64_t, uint64_t, const std::string&);
PIANOLA_H5_INSTANTIATE(float)
PIANOLA_H5_INSTANTIATE(double)
PIANOLA_H5_INSTANTIATE(uint8_t)
PIANOLA_H5_INSTANTIATE(uint32_t)
PIANOLA_H5_INSTANTIATE(uint64_t)
PIANOLA_H5_INSTANTIATE(int64_t)
#undef PIANOLA_H5_INSTANTIATE

}  // namespace pianola::dataset::h5
