// The client library's transports behind Client::connect and Subscriber::connect.
#pragma once

#include "service/client/client.h"

namespace fusion::client {

Result<std::unique_ptr<Client>> connect_zmq(const ClientOptions& options);
Result<std::unique_ptr<Subscriber>> subscribe_zmq(const std::string& endpoint,
                                                  const std::vector<std::string>& sessions,
                                                  const std::string& curve_server_key);
Result<std::unique_ptr<Client>> connect_ws(const ClientOptions& options);
Result<std::unique_ptr<Subscriber>> subscribe_ws(const std::string& endpoint,
                                                 const std::vector<std::string>& sessions);

}  // namespace fusion::client
