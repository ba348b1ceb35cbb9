// Recorded streams: a file of the protocol's own buffers, so that a live session can be played
// back (fusion-replay) or opened in the viewer without a service.
//
// Format: the 8 bytes "FSNREC1\n", then records of [uint64 little-endian server time in
// microseconds][uint32 little-endian length][length bytes of one Envelope buffer].
#pragma once

#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include "core/status.h"
#include "protocol/codec.h"

namespace fusion::protocol {

inline constexpr char kRecordMagic[8] = {'F', 'S', 'N', 'R', 'E', 'C', '1', '\n'};

struct Record {
  uint64_t time_us = 0;
  Message message;
};

class RecordWriter {
 public:
  static Result<RecordWriter> open(const std::string& path);
  Status write(uint64_t time_us, std::span<const uint8_t> buffer);
  Status write(uint64_t time_us, const Message& message) { return write(time_us, encode(message)); }

 private:
  std::string path_;
  std::ofstream out_;
};

// Reads a whole recording; a bad record fails naming the file and its byte offset.
Result<std::vector<Record>> read_recording(const std::string& path, const Limits& limits = {});

}  // namespace fusion::protocol
