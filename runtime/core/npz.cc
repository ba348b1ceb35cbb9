#include "core/npz.h"

#include <zip.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <memory>
#include <numeric>

#include "core/strings.h"

namespace fusion {
namespace {

struct DTypeInfo {
  DType dtype;
  const char* descr;
  size_t size;
};

constexpr DTypeInfo kDTypes[] = {
    {DType::kFloat32, "<f4", 4}, {DType::kFloat64, "<f8", 8}, {DType::kInt8, "|i1", 1},
    {DType::kInt16, "<i2", 2},   {DType::kInt32, "<i4", 4},   {DType::kInt64, "<i8", 8},
    {DType::kUInt8, "|u1", 1},   {DType::kUInt16, "<u2", 2},  {DType::kUInt32, "<u4", 4},
    {DType::kUInt64, "<u8", 8},  {DType::kBool, "|b1", 1},
};

const DTypeInfo* find_dtype(DType dtype) {
  for (const auto& info : kDTypes)
    if (info.dtype == dtype) return &info;
  return nullptr;
}

// Maps a descr to a dtype; '=' and '|' byte orders count as little-endian on this platform.
DType dtype_from_descr(std::string_view descr, size_t* item_size) {
  if (descr.size() >= 3 && (descr[0] == '<' || descr[0] == '|' || descr[0] == '=')) {
    const std::string_view body = descr.substr(1);
    for (const auto& info : kDTypes) {
      if (body == std::string_view(info.descr).substr(1)) {
        *item_size = info.size;
        return info.dtype;
      }
    }
    if (body[0] == 'U') {
      const long chars = std::strtol(std::string(body.substr(1)).c_str(), nullptr, 10);
      if (chars > 0) {
        *item_size = static_cast<size_t>(chars) * 4;
        return DType::kUnicode;
      }
    }
  }
  *item_size = 0;
  return DType::kUnsupported;
}

template <typename Out>
Result<std::vector<Out>> convert(const NpyArray& a) {
  const int64_t n = a.numel();
  std::vector<Out> out;
  bool short_data = false;
  auto copy = [&](auto tag) {
    using In = decltype(tag);
    // Arrays built by hand may not hold what their shape says: check before allocating.
    if (a.bytes.size() / sizeof(In) < static_cast<size_t>(n)) {
      short_data = true;
      return;
    }
    out.resize(static_cast<size_t>(n));
    for (int64_t i = 0; i < n; ++i) {
      In value;
      std::memcpy(&value, a.bytes.data() + i * sizeof(In), sizeof(In));
      out[static_cast<size_t>(i)] = static_cast<Out>(value);
    }
  };
  switch (a.dtype) {
    case DType::kFloat32:
      copy(float{});
      break;
    case DType::kFloat64:
      copy(double{});
      break;
    case DType::kInt8:
      copy(int8_t{});
      break;
    case DType::kInt16:
      copy(int16_t{});
      break;
    case DType::kInt32:
      copy(int32_t{});
      break;
    case DType::kInt64:
      copy(int64_t{});
      break;
    case DType::kUInt8:
      copy(uint8_t{});
      break;
    case DType::kUInt16:
      copy(uint16_t{});
      break;
    case DType::kUInt32:
      copy(uint32_t{});
      break;
    case DType::kUInt64:
      copy(uint64_t{});
      break;
    case DType::kBool:
      copy(uint8_t{});
      break;
    case DType::kUnicode:
    case DType::kUnsupported:
      return Status::error(ErrorCode::kUnsupported, cat("dtype '", a.descr, "' holds no numbers"));
  }
  if (short_data)
    return Status::error(ErrorCode::kParseError,
                         cat("array of shape ", a.shape_string(), " holds ", a.bytes.size(),
                             " bytes, too few for its '", a.descr, "' values"));
  return out;
}

template <typename T>
NpyArray make_array(DType dtype, std::vector<int64_t> shape, std::span<const T> values) {
  NpyArray a;
  a.dtype = dtype;
  a.descr = std::string(dtype_name(dtype));
  a.shape = std::move(shape);
  FUSION_CHECK(a.numel() == static_cast<int64_t>(values.size()), "shape does not match values");
  a.bytes.resize(values.size() * sizeof(T));
  if (!values.empty()) std::memcpy(a.bytes.data(), values.data(), a.bytes.size());
  return a;
}

// Finds `'key':` in a numpy header dict and returns the text after the colon.
Result<std::string_view> header_value(std::string_view header, std::string_view key,
                                      std::string_view what) {
  const std::string quoted = cat("'", key, "'");
  const size_t at = header.find(quoted);
  if (at == std::string_view::npos) {
    return Status::error(ErrorCode::kParseError,
                         cat(what, ": npy header has no '", key, "' field: ", header));
  }
  size_t colon = header.find(':', at + quoted.size());
  if (colon == std::string_view::npos) {
    return Status::error(ErrorCode::kParseError,
                         cat(what, ": npy header field '", key, "' has no value"));
  }
  std::string_view rest = header.substr(colon + 1);
  while (!rest.empty() && rest.front() == ' ') rest.remove_prefix(1);
  return rest;
}

// Reorders a Fortran-order array of `item` byte elements into C order.
std::vector<uint8_t> fortran_to_c(const std::vector<uint8_t>& in, const std::vector<int64_t>& shape,
                                  size_t item) {
  const size_t rank = shape.size();
  std::vector<uint8_t> out(in.size());
  const int64_t n = std::accumulate(shape.begin(), shape.end(), int64_t{1}, std::multiplies<>());
  std::vector<int64_t> index(rank, 0);
  for (int64_t c = 0; c < n; ++c) {
    // Fortran offset of the current C-order multi-index.
    int64_t f = 0, stride = 1;
    for (size_t d = 0; d < rank; ++d) {
      f += index[d] * stride;
      stride *= shape[d];
    }
    std::memcpy(out.data() + c * item, in.data() + f * item, item);
    for (size_t d = rank; d-- > 0;) {
      if (++index[d] < shape[d]) break;
      index[d] = 0;
    }
  }
  return out;
}

struct ZipCloser {
  void operator()(zip_t* z) const {
    if (z) zip_discard(z);
  }
};
struct ZipFileCloser {
  void operator()(zip_file_t* f) const {
    if (f) zip_fclose(f);
  }
};

std::string zip_open_error(int code) {
  zip_error_t error;
  zip_error_init_with_code(&error, code);
  std::string text = zip_error_strerror(&error);
  zip_error_fini(&error);
  return text;
}

}  // namespace

std::string_view dtype_name(DType dtype) {
  if (const auto* info = find_dtype(dtype)) return info->descr;
  return dtype == DType::kUnicode ? "<U" : "unsupported";
}

bool dtype_is_numeric(DType dtype) { return find_dtype(dtype) != nullptr; }

int64_t NpyArray::numel() const {
  return std::accumulate(shape.begin(), shape.end(), int64_t{1}, std::multiplies<>());
}

size_t NpyArray::item_size() const {
  const int64_t n = numel();
  return n == 0 ? 0 : bytes.size() / static_cast<size_t>(n);
}

std::string NpyArray::shape_string() const {
  std::string text = "(";
  for (size_t i = 0; i < shape.size(); ++i) text += cat(i ? ", " : "", shape[i]);
  if (shape.size() == 1) text += ",";
  return text + ")";
}

Result<std::vector<float>> NpyArray::to_float() const { return convert<float>(*this); }
Result<std::vector<double>> NpyArray::to_double() const { return convert<double>(*this); }
Result<std::vector<int64_t>> NpyArray::to_int64() const { return convert<int64_t>(*this); }

Result<std::string> NpyArray::to_string() const {
  if (dtype != DType::kUnicode || numel() != 1) {
    return Status::error(ErrorCode::kUnsupported, cat("expected one unicode string, found dtype '",
                                                      descr, "' with shape ", shape_string()));
  }
  std::string text;
  for (size_t i = 0; i + 4 <= bytes.size(); i += 4) {
    uint32_t code;
    std::memcpy(&code, bytes.data() + i, 4);
    if (code == 0) break;
    // UTF-8 encode.
    if (code < 0x80) {
      text += static_cast<char>(code);
    } else if (code < 0x800) {
      text += static_cast<char>(0xC0 | (code >> 6));
      text += static_cast<char>(0x80 | (code & 0x3F));
    } else if (code < 0x10000) {
      text += static_cast<char>(0xE0 | (code >> 12));
      text += static_cast<char>(0x80 | ((code >> 6) & 0x3F));
      text += static_cast<char>(0x80 | (code & 0x3F));
    } else {
      text += static_cast<char>(0xF0 | (code >> 18));
      text += static_cast<char>(0x80 | ((code >> 12) & 0x3F));
      text += static_cast<char>(0x80 | ((code >> 6) & 0x3F));
      text += static_cast<char>(0x80 | (code & 0x3F));
    }
  }
  return text;
}

NpyArray NpyArray::from_float(std::vector<int64_t> shape, std::span<const float> values) {
  return make_array(DType::kFloat32, std::move(shape), values);
}
NpyArray NpyArray::from_double(std::vector<int64_t> shape, std::span<const double> values) {
  return make_array(DType::kFloat64, std::move(shape), values);
}
NpyArray NpyArray::from_int64(std::vector<int64_t> shape, std::span<const int64_t> values) {
  return make_array(DType::kInt64, std::move(shape), values);
}
NpyArray NpyArray::from_int32(std::vector<int64_t> shape, std::span<const int32_t> values) {
  return make_array(DType::kInt32, std::move(shape), values);
}

NpyArray NpyArray::from_string(std::string_view text) {
  // ASCII and UTF-8 inputs alike are stored one code unit per character (callers pass ASCII).
  NpyArray a;
  a.dtype = DType::kUnicode;
  const size_t chars = std::max<size_t>(1, text.size());
  a.descr = cat("<U", chars);
  a.bytes.assign(chars * 4, 0);
  for (size_t i = 0; i < text.size(); ++i) {
    const uint32_t code = static_cast<unsigned char>(text[i]);
    std::memcpy(a.bytes.data() + i * 4, &code, 4);
  }
  return a;
}

Result<NpyArray> parse_npy(std::span<const uint8_t> image, std::string_view what) {
  static constexpr uint8_t kMagic[] = {0x93, 'N', 'U', 'M', 'P', 'Y'};
  if (image.size() < 10 || std::memcmp(image.data(), kMagic, sizeof(kMagic)) != 0) {
    return Status::error(ErrorCode::kParseError, cat(what, ": not an .npy image (bad magic)"));
  }
  const int major = image[6];
  size_t header_len = 0, offset = 0;
  if (major == 1) {
    header_len = image[8] | (static_cast<size_t>(image[9]) << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (image.size() < 12) {
      return Status::error(ErrorCode::kParseError, cat(what, ": truncated .npy header"));
    }
    header_len = image[8] | (static_cast<size_t>(image[9]) << 8) |
                 (static_cast<size_t>(image[10]) << 16) | (static_cast<size_t>(image[11]) << 24);
    offset = 12;
  } else {
    return Status::error(ErrorCode::kUnsupported,
                         cat(what, ": .npy version ", major, " is not supported (1 to 3 are)"));
  }
  if (offset + header_len > image.size()) {
    return Status::error(ErrorCode::kParseError, cat(what, ": truncated .npy header"));
  }
  const std::string_view header(reinterpret_cast<const char*>(image.data() + offset), header_len);

  NpyArray a;
  // descr: a quoted string for plain dtypes; a list for structured ones (unsupported).
  FUSION_ASSIGN_OR_RETURN(std::string_view descr_text, header_value(header, "descr", what));
  size_t item = 0;
  if (!descr_text.empty() && descr_text.front() == '\'') {
    const size_t end = descr_text.find('\'', 1);
    if (end == std::string_view::npos) {
      return Status::error(ErrorCode::kParseError, cat(what, ": unterminated descr in header"));
    }
    a.descr = std::string(descr_text.substr(1, end - 1));
    a.dtype = dtype_from_descr(a.descr, &item);
  } else {
    a.descr = "structured";
    a.dtype = DType::kUnsupported;
  }

  FUSION_ASSIGN_OR_RETURN(std::string_view fortran_text,
                          header_value(header, "fortran_order", what));
  const bool fortran = fortran_text.starts_with("True");

  FUSION_ASSIGN_OR_RETURN(std::string_view shape_text, header_value(header, "shape", what));
  if (shape_text.empty() || shape_text.front() != '(') {
    return Status::error(ErrorCode::kParseError, cat(what, ": shape is not a tuple"));
  }
  const size_t close = shape_text.find(')');
  if (close == std::string_view::npos) {
    return Status::error(ErrorCode::kParseError, cat(what, ": unterminated shape tuple"));
  }
  std::string dims(shape_text.substr(1, close - 1));
  for (char* p = dims.data(); *p;) {
    while (*p == ' ' || *p == ',') ++p;
    if (!*p) break;
    char* end = nullptr;
    const long long dim = std::strtoll(p, &end, 10);
    if (end == p || dim < 0) {
      return Status::error(ErrorCode::kParseError, cat(what, ": bad shape '", dims, "'"));
    }
    a.shape.push_back(dim);
    p = end;
  }

  // The element count must not overflow (numel() multiplies the dimensions).
  int64_t count = 1;
  for (int64_t dim : a.shape)
    if (__builtin_mul_overflow(count, dim, &count))
      return Status::error(ErrorCode::kParseError,
                           cat(what, ": shape '", dims, "' holds more elements than any file"));

  const size_t data_offset = offset + header_len;
  const size_t available = image.size() - data_offset;
  if (a.dtype == DType::kUnsupported) {
    // Keep the raw payload; only a caller that needs the values gets an error.
    a.bytes.assign(image.begin() + static_cast<std::ptrdiff_t>(data_offset), image.end());
    return a;
  }
  if (item > 0 && static_cast<uint64_t>(count) > available / item) {
    return Status::error(
        ErrorCode::kParseError,
        cat(what, ": truncated data: shape ", a.shape_string(), " of '", a.descr, "' needs ",
            static_cast<double>(count) * static_cast<double>(item), " bytes, found ", available));
  }
  const size_t expected = static_cast<size_t>(count) * item;
  a.bytes.assign(image.begin() + static_cast<std::ptrdiff_t>(data_offset),
                 image.begin() + static_cast<std::ptrdiff_t>(data_offset + expected));
  if (fortran && a.shape.size() > 1) a.bytes = fortran_to_c(a.bytes, a.shape, item);
  return a;
}

std::vector<uint8_t> serialize_npy(const NpyArray& array) {
  std::string header = cat("{'descr': '", array.descr,
                           "', 'fortran_order': False, 'shape': ", array.shape_string(), ", }");
  // Pad with spaces so that magic + length + header + '\n' is a multiple of 64 bytes.
  const size_t unpadded = 10 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header.push_back('\n');
  std::vector<uint8_t> out = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0};
  out.push_back(static_cast<uint8_t>(header.size() & 0xFF));
  out.push_back(static_cast<uint8_t>(header.size() >> 8));
  out.insert(out.end(), header.begin(), header.end());
  out.insert(out.end(), array.bytes.begin(), array.bytes.end());
  return out;
}

Result<NpzArchive> NpzArchive::read(const std::string& path) {
  int open_error = 0;
  std::unique_ptr<zip_t, ZipCloser> archive(zip_open(path.c_str(), ZIP_RDONLY, &open_error));
  if (!archive) {
    const ErrorCode code = open_error == ZIP_ER_NOENT || open_error == ZIP_ER_OPEN
                               ? ErrorCode::kNotFound
                               : ErrorCode::kParseError;
    return Status::error(
        code, cat("'", path, "': cannot open as .npz (zip): ", zip_open_error(open_error)));
  }
  NpzArchive result;
  result.path_ = path;
  std::error_code size_error;
  const uintmax_t file_bytes = std::filesystem::file_size(path, size_error);
  const zip_int64_t count = zip_get_num_entries(archive.get(), 0);
  for (zip_int64_t i = 0; i < count; ++i) {
    zip_stat_t stat;
    if (zip_stat_index(archive.get(), static_cast<zip_uint64_t>(i), 0, &stat) != 0) {
      return Status::error(ErrorCode::kParseError,
                           cat("'", path, "': member ", i, ": ", zip_strerror(archive.get())));
    }
    std::string name = stat.name;
    const std::string what = cat("'", path, "': array '", name, "'");
    std::unique_ptr<zip_file_t, ZipFileCloser> file(
        zip_fopen_index(archive.get(), static_cast<zip_uint64_t>(i), 0));
    if (!file) {
      return Status::error(ErrorCode::kParseError, cat(what, ": ", zip_strerror(archive.get())));
    }
    // Deflate expands at most ~1032:1, so a member claiming more is corrupt (or a zip bomb): refuse
    // it before allocating what it claims.
    if ((stat.valid & ZIP_STAT_SIZE) == 0 || (stat.valid & ZIP_STAT_COMP_SIZE) == 0 || size_error ||
        stat.comp_size > file_bytes || stat.size > stat.comp_size * 1100 + 4096) {
      return Status::error(ErrorCode::kParseError,
                           cat(what, ": corrupt member (claims ", stat.size, " bytes from ",
                               stat.comp_size, " compressed)"));
    }
    std::vector<uint8_t> image(static_cast<size_t>(stat.size));
    const zip_int64_t got = zip_fread(file.get(), image.data(), image.size());
    if (got != static_cast<zip_int64_t>(image.size())) {
      return Status::error(ErrorCode::kParseError,
                           cat(what, ": truncated or corrupt member (read ", got, " of ",
                               image.size(), " bytes): ", zip_file_strerror(file.get())));
    }
    if (name.ends_with(".npy")) name.resize(name.size() - 4);
    FUSION_ASSIGN_OR_RETURN(NpyArray array, parse_npy(image, what));
    result.arrays_[name] = std::move(array);
  }
  return result;
}

Status NpzArchive::write(const std::string& path, bool compress) const {
  int open_error = 0;
  std::unique_ptr<zip_t, ZipCloser> archive(
      zip_open(path.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &open_error));
  if (!archive) {
    return Status::error(ErrorCode::kIoError,
                         cat("'", path, "': cannot create: ", zip_open_error(open_error)));
  }
  // libzip reads the buffers at zip_close(), so they must live until then.
  std::vector<std::vector<uint8_t>> images;
  images.reserve(arrays_.size());
  for (const auto& [name, array] : arrays_) {
    images.push_back(serialize_npy(array));
    const auto& image = images.back();
    zip_source_t* source = zip_source_buffer(archive.get(), image.data(), image.size(), 0);
    const std::string member = name + ".npy";
    const zip_int64_t index =
        source ? zip_file_add(archive.get(), member.c_str(), source, ZIP_FL_OVERWRITE) : -1;
    if (index < 0) {
      if (source) zip_source_free(source);
      return Status::error(ErrorCode::kIoError, cat("'", path, "': cannot add '", member,
                                                    "': ", zip_strerror(archive.get())));
    }
    zip_set_file_compression(archive.get(), static_cast<zip_uint64_t>(index),
                             compress ? ZIP_CM_DEFLATE : ZIP_CM_STORE, 0);
  }
  if (zip_close(archive.get()) != 0) {
    return Status::error(ErrorCode::kIoError,
                         cat("'", path, "': cannot write: ", zip_strerror(archive.get())));
  }
  archive.release();  // zip_close freed it
  return ok_status();
}

bool NpzArchive::contains(std::string_view name) const {
  return arrays_.find(name) != arrays_.end();
}

void NpzArchive::erase(std::string_view name) {
  if (auto it = arrays_.find(name); it != arrays_.end()) arrays_.erase(it);
}

Result<const NpyArray*> NpzArchive::get(std::string_view name) const {
  const auto it = arrays_.find(name);
  if (it == arrays_.end()) {
    return Status::error(ErrorCode::kNotFound, cat("'", path_, "': array '", name, "' is missing"));
  }
  return &it->second;
}

Result<const NpyArray*> NpzArchive::get(std::string_view name,
                                        std::span<const int64_t> expected_shape,
                                        std::string_view expected_text) const {
  FUSION_ASSIGN_OR_RETURN(const NpyArray* array, get(name));
  bool match = array->shape.size() == expected_shape.size();
  for (size_t d = 0; match && d < expected_shape.size(); ++d) {
    match = expected_shape[d] < 0 || expected_shape[d] == array->shape[d];
  }
  if (!match) {
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("'", path_, "': array '", name, "' has shape ", array->shape_string(),
                             ", expected ", expected_text));
  }
  if (!dtype_is_numeric(array->dtype)) {
    return Status::error(
        ErrorCode::kUnsupported,
        cat("'", path_, "': array '", name, "' has non-numeric dtype '", array->descr, "'"));
  }
  return array;
}

}  // namespace fusion
