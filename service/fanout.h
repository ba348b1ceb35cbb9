// Where finished poses go besides the client that asked: every transport that has subscribers.
// Sinks are added at start-up, before any thread publishes; publish() is thread-safe.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "protocol/messages.h"

namespace fusion::service {

using Buffer = std::shared_ptr<const std::vector<uint8_t>>;
inline Buffer shared(std::vector<uint8_t> bytes) {
  return std::make_shared<const std::vector<uint8_t>>(std::move(bytes));
}

// A pose as the answering thread made it: the frame itself (valid during publish() only) and its
// encoded bytes (shared: a sink that sends later keeps the buffer, never re-encodes or decodes).
struct PublishedPose {
  const protocol::PoseFrame& frame;
  Buffer bytes;
};

class PoseSink {
 public:
  virtual ~PoseSink() = default;
  // Must not block: a sink that cannot keep up keeps only the newest pose per session.
  virtual void publish(const std::string& session, const PublishedPose& pose) = 0;
};

class Fanout {
 public:
  void add(PoseSink* sink) { sinks_.push_back(sink); }
  void publish(const std::string& session, const PublishedPose& pose) const {
    for (PoseSink* s : sinks_) s->publish(session, pose);
  }

 private:
  std::vector<PoseSink*> sinks_;
};

}  // namespace fusion::service
