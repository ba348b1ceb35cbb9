// The planner against a loopback stub of an OpenAI-compatible endpoint (the real one is the
// user's): the real HTTP client, the real validation and retries.
#include "service/planner/planner.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <deque>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

namespace fusion::planner {
namespace {

using nlohmann::json;

// Answers each POST with the next scripted reply: {status, assistant text} or a delay.
class StubEndpoint {
 public:
  struct Reply {
    int status = 200;
    std::string content;  // the assistant's message; raw body when status != 200
    int delay_ms = 0;
  };
  explicit StubEndpoint(std::deque<Reply> replies) : replies_(std::move(replies)) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    int one = 1;
    setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    ::listen(fd_, 4);
    thread_ = std::thread([this] { serve(); });
  }
  ~StubEndpoint() {
    stop_ = true;
    ::shutdown(fd_, SHUT_RDWR);
    ::close(fd_);
    thread_.join();
  }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_) + "/v1"; }
  std::vector<std::string> requests() {
    std::lock_guard lock(mutex_);
    return requests_;
  }

 private:
  void serve() {
    while (!stop_) {
      const int c = ::accept(fd_, nullptr, nullptr);
      if (c < 0) return;
      std::string request;
      char buf[8192];
      size_t need = std::string::npos;
      while (need == std::string::npos || request.size() < need) {
        const ssize_t n = ::recv(c, buf, sizeof buf, 0);
        if (n <= 0) break;
        request.append(buf, static_cast<size_t>(n));
        const auto head = request.find("\r\n\r\n");
        if (head != std::string::npos && need == std::string::npos) {
          const auto cl = request.find("Content-Length: ");
          need = head + 4 + (cl == std::string::npos ? 0 : std::stoul(request.substr(cl + 16)));
        }
      }
      Reply r;
      {
        std::lock_guard lock(mutex_);
        requests_.push_back(request);
        if (!replies_.empty()) {
          r = replies_.front();
          replies_.pop_front();
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(r.delay_ms));
      const std::string body =
          r.status == 200
              ? json{{"choices", {{{"message", {{"role", "assistant"}, {"content", r.content}}}}}}}
                    .dump()
              : r.content;
      const std::string response =
          "HTTP/1.1 " + std::to_string(r.status) +
          " X\r\nContent-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) +
          "\r\nConnection: close\r\n\r\n" + body;
      (void)::send(c, response.data(), response.size(), MSG_NOSIGNAL);
      ::close(c);
    }
  }
  int fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::mutex mutex_;
  std::deque<Reply> replies_;
  std::vector<std::string> requests_;
};

const char* kClap =
    R"(Here you go: ```json {"name": "clap", "instruction": "clap", "duration_s": 4, "contacts": [{"a": "left_palm", "b": "right_palm", "start_s": 1.0, "end_s": 1.3}]} ```)";

Planner planner(const std::string& url, double timeout_s = 5) {
  PlannerConfig c;
  c.url = url;
  c.api_key = "sk-test-key";
  c.timeout_s = timeout_s;
  return Planner(c, body::BodyModel::default_body(), {});
}

TEST(Planner, AsksWithTheSitesAndReturnsAValidatedPlan) {
  StubEndpoint stub({{200, kClap, 0}});
  Result<dno::ContactPlan> p = planner(stub.url()).plan("clap your hands");
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_EQ(p.value().contacts.size(), 1u);
  EXPECT_EQ(p.value().contacts[0].a, "left_palm");
  const auto requests = stub.requests();
  ASSERT_EQ(requests.size(), 1u);
  EXPECT_NE(requests[0].find("POST /v1/chat/completions"), std::string::npos);
  EXPECT_NE(requests[0].find("Authorization: Bearer sk-test-key"), std::string::npos);
  EXPECT_NE(requests[0].find("right_index_tip"), std::string::npos);  // the site list
  EXPECT_NE(requests[0].find("clap your hands"), std::string::npos);
}

TEST(Planner, RetriesWithWhatWasWrong) {
  StubEndpoint stub(
      {{200, "I think you should clap.", 0},
       {200, R"({"contacts": [{"a": "left_plam", "b": "right_palm", "start_s": 1, "end_s": 2}]})",
        0},
       {200, kClap, 0}});
  Result<dno::ContactPlan> p = planner(stub.url()).plan("clap");
  ASSERT_TRUE(p.ok()) << p.status().message();
  const auto requests = stub.requests();
  ASSERT_EQ(requests.size(), 3u);
  EXPECT_NE(requests[1].find("not a valid plan"), std::string::npos);
  EXPECT_NE(requests[2].find("unknown site 'left_plam'"), std::string::npos);
}

TEST(Planner, GivesUpWithTheLastReason) {
  const std::string bad =
      R"({"contacts": [{"a": "left_palm", "b": "right_palm", "start_s": 3, "end_s": 9}]})";
  StubEndpoint stub({{200, bad, 0}, {200, bad, 0}, {200, bad, 0}});
  Result<dno::ContactPlan> p = planner(stub.url()).plan("clap");
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find("no valid plan after 3 answers"), std::string::npos);
  EXPECT_NE(p.status().message().find("within the plan's 0-4 s"), std::string::npos)
      << p.status().message();
}

TEST(Planner, AnEndpointThatTimesOutOrFailsSaysSo) {
  {
    StubEndpoint stub({{200, kClap, 2000}});
    Result<dno::ContactPlan> p = planner(stub.url(), 0.5).plan("clap");
    ASSERT_FALSE(p.ok());
    EXPECT_NE(p.status().message().find("no answer within 0.5 s"), std::string::npos)
        << p.status().message();
  }
  {
    StubEndpoint stub({{500, R"({"error": "overloaded"})", 0}});
    Result<dno::ContactPlan> p = planner(stub.url()).plan("clap");
    ASSERT_FALSE(p.ok());
    EXPECT_NE(p.status().message().find("HTTP 500"), std::string::npos) << p.status().message();
    EXPECT_EQ(p.status().message().find("sk-test-key"), std::string::npos);  // never echoed
  }
  {
    StubEndpoint stub({{200, "", 0}});
    stub.requests();
    Result<dno::ContactPlan> p = planner("http://127.0.0.1:1/v1").plan("clap");
    ASSERT_FALSE(p.ok());
    EXPECT_NE(p.status().message().find("language model at http://127.0.0.1:1/v1"),
              std::string::npos);
  }
  Result<dno::ContactPlan> none = planner("").plan("clap");
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.status().message().find("FUSION_LLM_URL"), std::string::npos);
}

}  // namespace
}  // namespace fusion::planner
