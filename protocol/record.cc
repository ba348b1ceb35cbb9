#include "protocol/record.h"

#include <cstring>

#include "core/strings.h"

namespace fusion::protocol {
namespace {

template <typename T>
void put(std::ofstream& out, T value) {
  unsigned char bytes[sizeof(T)];
  for (size_t i = 0; i < sizeof(T); ++i) bytes[i] = static_cast<unsigned char>(value >> (8 * i));
  out.write(reinterpret_cast<const char*>(bytes), sizeof bytes);
}

template <typename T>
bool get(std::ifstream& in, T* value) {
  unsigned char bytes[sizeof(T)];
  if (!in.read(reinterpret_cast<char*>(bytes), sizeof bytes)) return false;
  *value = 0;
  for (size_t i = 0; i < sizeof(T); ++i) *value |= static_cast<T>(bytes[i]) << (8 * i);
  return true;
}

}  // namespace

Result<RecordWriter> RecordWriter::open(const std::string& path) {
  RecordWriter w;
  w.path_ = path;
  w.out_.open(path, std::ios::binary | std::ios::trunc);
  if (!w.out_) return Status::error(ErrorCode::kIoError, cat("'", path, "': cannot create"));
  w.out_.write(kRecordMagic, sizeof kRecordMagic);
  return w;
}

Status RecordWriter::write(uint64_t time_us, std::span<const uint8_t> buffer) {
  put<uint64_t>(out_, time_us);
  put<uint32_t>(out_, static_cast<uint32_t>(buffer.size()));
  out_.write(reinterpret_cast<const char*>(buffer.data()),
             static_cast<std::streamsize>(buffer.size()));
  out_.flush();
  if (!out_) return Status::error(ErrorCode::kIoError, cat("'", path_, "': write failed"));
  return ok_status();
}

Result<std::vector<Record>> read_recording(const std::string& path, const Limits& limits) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::error(ErrorCode::kNotFound, cat("'", path, "': cannot open"));
  char magic[sizeof kRecordMagic];
  if (!in.read(magic, sizeof magic) || std::memcmp(magic, kRecordMagic, sizeof magic) != 0)
    return Status::error(ErrorCode::kParseError,
                         cat("'", path, "': not a fusion recording (no FSNREC1 header)"));
  std::vector<Record> records;
  std::vector<uint8_t> buffer;
  for (;;) {
    const auto offset = static_cast<long long>(in.tellg());
    uint64_t time_us = 0;
    if (!get(in, &time_us)) break;
    uint32_t size = 0;
    if (!get(in, &size) || size > limits.max_bytes)
      return Status::error(ErrorCode::kParseError,
                           cat("'", path, "' at byte ", offset, ": bad record length"));
    buffer.resize(size);
    if (!in.read(reinterpret_cast<char*>(buffer.data()), size))
      return Status::error(ErrorCode::kParseError,
                           cat("'", path, "' at byte ", offset, ": truncated record"));
    Result<Message> m = decode(buffer, limits);
    if (!m.ok()) return m.status().with_context(cat("'", path, "' at byte ", offset));
    records.push_back({time_us, std::move(m).value()});
  }
  return records;
}

}  // namespace fusion::protocol
