// The one place FlatBuffers buffers become messages and back. Every incoming buffer is verified
// (identifier, offsets, size and depth limits) and then checked field by field (counts of
// arrays, finite numbers, known flags) before anything reads it; a bad buffer yields a Status
// naming the message and field, never a crash. Stateless and thread-safe.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "core/status.h"
#include "protocol/messages.h"

namespace fusion::protocol {

struct Limits {
  size_t max_bytes = 64 * 1024;  // a tracker frame with two full hands is about 2 KB
  unsigned max_depth = 8;
  unsigned max_tables = 512;
  size_t max_string = 256;
  size_t max_sessions = 1024;  // Subscribe and SessionList entries
  // A tracker frame that is not a body is refused: a position farther than this from the
  // origin, a fingertip or hand joint farther than max_finger_reach_m from its wrist, a wrist
  // farther than max_wrist_reach_m from the head.
  float room_radius_m = 1000;
  float max_finger_reach_m = 0.30f;
  float max_wrist_reach_m = 1.5f;
};

Result<Message> decode(std::span<const uint8_t> bytes, const Limits& limits = {});

// A finished buffer with the file identifier.
std::vector<uint8_t> encode(const Message& message);

}  // namespace fusion::protocol
